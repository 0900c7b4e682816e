"""The 2-D drawing world and its simulated teacher (thesis §4.1)."""

import numpy as np
import pytest

from teachable.worlds import DrawingTeacher, DrawingWorkspace, DrawingWorld


def test_demonstrations_reach_the_goal_and_vary():
    teacher = DrawingTeacher(imperfection=0.02, random_state=0)
    goal = np.array([7.0, 8.0])
    a, b = teacher.demonstrate(goal), teacher.demonstrate(goal)
    for demo in (a, b):
        np.testing.assert_allclose(demo[0], [5.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(demo[-1], goal, atol=1e-12)
        assert 60 <= len(demo) <= 120
    assert len(a) != len(b) or not np.allclose(a, b)


def test_paths_are_smooth_and_not_linear_in_the_goal():
    teacher = DrawingTeacher()
    g1, g2 = np.array([2.0, 6.0]), np.array([8.0, 6.0])
    p1, p2, pm = (teacher.ideal_path(g, 50) for g in (g1, g2, (g1 + g2) / 2))
    # a model linear in the goal would predict the average path for the average goal
    assert np.max(np.abs(pm - (p1 + p2) / 2)) > 0.3
    # smooth: second differences small compared with the path length
    assert np.max(np.abs(np.diff(p1, 2, axis=0))) < 0.05


def test_obstacle_variant_bends_around_the_obstacle():
    plain = DrawingTeacher(DrawingWorkspace())
    goal = [5.0, 8.0]
    middle = plain.ideal_path(goal, 51)[25]            # an obstacle right on the plain path
    obstacle = (middle[0], middle[1], 0.7)
    around = DrawingTeacher(DrawingWorkspace(obstacle=obstacle))
    ws = DrawingWorkspace(obstacle=obstacle)
    assert ws.hits_obstacle(plain.ideal_path(goal, 200))
    path = around.ideal_path(goal, 200)
    assert not ws.hits_obstacle(path)
    np.testing.assert_allclose(path[-1], goal, atol=1e-9)


def test_world_tracks_with_small_error_and_reports_the_end():
    world = DrawingWorld(random_state=0, tracking_noise=0.02, lag=0.1)
    path = DrawingTeacher().ideal_path([3.0, 7.0], 50)
    execution = world.execute(path)
    error = np.linalg.norm(execution.trajectory - path, axis=1)
    assert error.max() < 0.5 and error.mean() < 0.2
    np.testing.assert_array_equal(execution.reached, execution.trajectory[-1])
    assert execution.info == {"collision": False}


def test_bad_input():
    with pytest.raises(ValueError, match="Expected goal with shape \\(2,\\)"):
        DrawingTeacher().ideal_path([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="lag"):
        DrawingWorld(lag=1.5)
    with pytest.raises(ValueError, match=r"Expected trajectory with shape \(n_steps, 2\)"):
        DrawingWorld().execute(np.zeros((5, 3)))
