site_name: teachable
site_description: >-
  Incremental imitation learning with estimation of uncertainty: ProMPs and Gaussian processes,
  active requests, self-exploration, refinement and a safety gate.
docs_dir: docs
exclude_docs: |
  _ext/
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/_ext/sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: __all__
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Tutorials:
      - A first skill: tutorials/first-skill.md
      - Real data and calibrated bands: tutorials/real-data.md
      - The gate: tutorials/gate.md
      - The teaching page: tutorials/page.md
      - The simulated arm: tutorials/arm.md
      - The skill store: tutorials/store.md
      - Your own robot: tutorials/your-robot.md
  - Guides:
      - Architecture: architecture.md
      - The mathematics: mathematics.md
      - Calibrated bands: calibration.md
      - The skill store: store.md
      - The page and its API: web.md
      - The arm in detail: arm.md
      - Teach from your own robot: robots.md
      - Experiments: experiments.md
      - Performance: performance.md
  - API reference:
      - Skill and Prediction: reference/skill.md
      - teachable.teaching: reference/teaching.md
      - teachable.store: reference/store.md
      - teachable.io: reference/io.md
      - teachable.worlds: reference/worlds.md
