"""The reproduction's tests (a package, so that its conftest and helpers do not shadow the
library's tests/conftest.py when both run in one pytest)."""
