"""PyBullet, imported lazily and quietly, and a client whose functions are bound once."""

from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["INSTALL_HINT", "import_pybullet", "quiet_c_stdout", "BoundClient", "ClientOwner"]

INSTALL_HINT = "pip install 'teachable[sim]'"


@contextlib.contextmanager
def quiet_c_stdout():
    """Silence what C code writes to the process' stdout (PyBullet prints ``argv[0]=`` on every
    connect and its build time on import, which would break progress bars and CLI output)."""
    fd = 1                                  # C writes to file descriptor 1, whatever sys.stdout is
    try:
        saved = os.dup(fd)
    except OSError:                         # no descriptor 1 at all: nothing to silence
        yield
        return
    with contextlib.suppress(AttributeError, OSError, ValueError):
        sys.stdout.flush()
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        with contextlib.suppress(AttributeError, OSError, ValueError):
            sys.stdout.flush()
        _flush_c_stdio()      # C's stdio buffers a pipe: flush it while it still goes nowhere
        os.dup2(saved, fd)
        os.close(saved)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):   # no C library to flush (non-POSIX): nothing to do
        pass


def import_pybullet():
    """Import PyBullet lazily.

    Returns
    -------
    (pybullet, pybullet_data, bullet_client)

    Raises
    ------
    ImportError
        Naming the optional extra, when PyBullet is not installed.
    """
    try:
        with quiet_c_stdout():          # PyBullet prints its build time on import
            import pybullet
            import pybullet_data
            from pybullet_utils import bullet_client
    except ImportError as error:
        raise ImportError("The simulated arm (teachable.worlds.arm) needs PyBullet, an optional "
                          f"extra: {INSTALL_HINT}") from error
    return pybullet, pybullet_data, bullet_client


class BoundClient:
    """A ``BulletClient`` whose functions are bound to the client once, not at every call.

    ``BulletClient.__getattr__`` builds a new ``functools.partial`` (after an
    ``inspect.isbuiltin`` check) at every attribute access, and the arm makes a physics step
    and two contact queries per 1/240 s; the bound functions are the same, so are the results
    (docs/performance.md has the measurement).
    """

    def __init__(self, client) -> None:
        self._client = client            # kept alive: its __del__ disconnects

    def __getattr__(self, name: str):
        value = getattr(self._client, name)
        setattr(self, name, value)       # later lookups find it in the instance dict
        return value


class ClientOwner:
    """A world that owns one physics client (``self.client``): closing disconnects it, once;
    a ``with`` block closes it; a closed world refuses to be used."""

    client = None

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if getattr(self, "client", None) is not None:
            try:
                self.client.disconnect()
            except Exception:   # already gone (e.g. interpreter shutdown)
                pass
            self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    def _check_open(self) -> None:
        if self.client is None:
            raise RuntimeError(f"this {type(self).__name__} was closed: create a new one")


def joint_limits(client, robot: int, n_joints: int):
    """``(lower, upper, max_force)`` of the first ``n_joints`` joints, each shape (n_joints,),
    as the URDF states them."""
    import numpy as np

    info = [client.getJointInfo(robot, j) for j in range(n_joints)]
    return (np.array([i[8] for i in info]), np.array([i[9] for i in info]),
            np.array([i[10] for i in info]))


def add_table(client, p, scene) -> int:
    """The scene's table: a fixed box of ``scene.table_half_extents`` at ``scene.table_center``."""
    half = scene.table_half_extents
    return client.createMultiBody(
        0, client.createCollisionShape(p.GEOM_BOX, halfExtents=half),
        client.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.72, 0.56, 0.38, 1]),
        list(scene.table_center))


def camera_image(client, p, camera: dict, width: int, height: int, remove=()):
    """PyBullet's TinyRenderer picture, shape (height, width, 3) uint8, from ``camera``
    (``target``, ``distance``, ``yaw``, ``pitch`` in degrees); the visual-only bodies in
    ``remove`` are removed afterwards."""
    import numpy as np

    view = client.computeViewMatrixFromYawPitchRoll(list(camera["target"]), camera["distance"],
                                                    camera["yaw"], camera["pitch"], 0.0, 2)
    projection = client.computeProjectionMatrixFOV(45.0, width / height, 0.05, 6.0)
    _, _, rgba, _, _ = client.getCameraImage(width, height, view, projection,
                                             renderer=p.ER_TINY_RENDERER,
                                             lightDirection=[0.6, -0.4, 1.0], shadow=1)
    for body in remove:
        client.removeBody(body)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
