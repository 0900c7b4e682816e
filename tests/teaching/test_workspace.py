"""The workspace as a safety limit (issue 12.7): one demonstration to (1000, -1000) on the 10 cm
sheet made a neighbouring goal look certain and exploration then recorded a path reaching
(967, -967). Now the sheet (plus 1 cm) bounds every path the gate runs and every item a session
or the page records."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from teachable import Skill
from teachable.teaching import Gate, TeachingSession
from teachable.teaching.workspace import Bounds, OutsideWorkspaceError
from teachable.worlds import DrawingWorld


class CountingWorld(DrawingWorld):
    def __init__(self):
        super().__init__(random_state=0)
        self.calls = 0

    def execute(self, trajectory, speed=1.0):
        self.calls += 1
        return super().execute(trajectory, speed)


def far_off_skill():
    """A skill whose only demonstrations go far off the sheet: certain near them."""
    skill = Skill(5, 50, 1e-4, kernel=ConstantKernel(1.0, "fixed") * RBF(4.0, "fixed"),
                  noise=2.5e-3, promp_noise=1e-4)
    s = np.linspace(0, 1, 40)[:, None]
    for goal in ([6.0, 6.0], [6.5, 6.0], [6.0, 6.5]):
        far = np.array([5.0, 0.0]) + s * (np.array([1000.0, -1000.0]) - [5.0, 0.0])
        skill.add_demonstration(goal, far)
    return skill


def test_the_gate_refuses_a_certain_path_that_leaves_the_sheet():
    skill, world = far_off_skill(), CountingWorld()
    session = TeachingSession(skill, [[6.2, 6.2]], unc_max=0.2, world=world)
    assert session.uncertainties[0] < 0.2                      # certain, and wrong
    with pytest.raises(OutsideWorkspaceError, match="predicted path inside the workspace"):
        session.execute_prediction([6.2, 6.2])
    with pytest.raises(OutsideWorkspaceError):
        session.explore(0)
    assert world.calls == 0 and skill.n_demonstrations == 3   # nothing ran, nothing learned


def test_a_session_refuses_items_outside_the_workspace():
    skill = Skill()
    session = TeachingSession(skill, [[5.0, 5.0]], unc_max=0.2, world=DrawingWorld())
    far = np.array([[5.0, 0.0], [500.0, -300.0], [6.0, 6.0]])
    with pytest.raises(OutsideWorkspaceError, match=r"sample 1 at \[500.0, -300.0\]"):
        session.demonstrate(0, far)
    with pytest.raises(OutsideWorkspaceError, match="correction"):
        session.correct([5.0, 5.0], far)
    assert skill.n_demonstrations == 0 and session.human_demonstrations == 0
    inside = np.array([[5.0, 0.0], [5.5, 2.5], [5.0, 5.0]])
    session.demonstrate(0, inside)                             # the sheet is fine
    assert skill.n_demonstrations == 1


def test_bounds_check_and_refuse_bad_boxes():
    box = Bounds((0.0, 0.0), (1.0, 2.0))
    assert box.contains([[0.5, 2.0], [1.5, 0.0]]).tolist() == [True, False]
    with pytest.raises(ValueError, match="a joint path with 2 coordinates per sample"):
        box.check(np.ones((4, 3)), "a joint path")            # another space: an error
    with pytest.raises(ValueError, match="2 coordinates"):
        box.contains(np.ones((4, 7)))
    with pytest.raises(ValueError, match="low < high"):
        Bounds((0.0, 1.0), (1.0, 1.0))


class BoxedPoseWorld:
    """A world for 7-D paths whose bounds are a 3-D box (another space): it records calls."""

    bounds = Bounds((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0))

    def __init__(self):
        self.calls = 0

    def execute(self, trajectory, speed=1.0):
        self.calls += 1
        raise AssertionError("a path the gate could not check was executed")


def test_a_box_of_another_dimension_is_an_error_never_a_skip():
    rng = np.random.default_rng(0)
    skill = Skill(5, 20, 1e-4, noise=1e-3)
    for c in ([0.0], [1.0]):          # a 7-D path ending 3 m away: far outside the 3-D box
        skill.add_demonstration(c, np.linspace(0, 3.0, 20)[:, None] * np.ones(7)
                                + 1e-3 * rng.standard_normal((20, 7)))
    world = BoxedPoseWorld()
    with pytest.raises(ValueError, match="3 coordinates per sample"):
        Gate(0.5).execute_prediction(skill, world, [0.5])
    session = TeachingSession(skill, unc_max=0.5, world=world)
    with pytest.raises(ValueError, match="3 coordinates per sample"):
        session.execute_prediction([0.5])
    with pytest.raises(ValueError, match="3 coordinates per sample"):
        session.demonstrate([0.2], np.zeros((20, 7)))
    with pytest.raises(ValueError, match="3 coordinates per sample"):
        Gate(0.5, bounds=world.bounds).judge([0.1], paths=np.zeros((1, 20, 7)))
    assert world.calls == 0 and skill.n_demonstrations == 2


def test_the_page_refuses_a_demonstration_off_the_sheet(tmp_path):
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient

    from teachable.web.app import create_app

    with TestClient(create_app(tmp_path / "page.db"), headers={"X-Teachable": "1"}) as client:
        far = {"context": [6.1, 5.35], "trajectory": [[5, 0], [500, -500], [1000, -1000]]}
        response = client.post("/api/demonstrations", json=far)
        assert response.status_code == 422 and "trajectory" in response.text
        assert client.get("/api/state").json()["items"] == []
        near = {"context": [6.1, 5.35], "trajectory": [[5, 0], [5.4, 2.5], [6.1, 5.35]]}
        assert client.post("/api/demonstrations", json=near).status_code == 201
