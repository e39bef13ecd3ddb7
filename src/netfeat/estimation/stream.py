"""The estimator contract of a real stream (stereo, visual-inertial): :class:`StreamEstimator`, and its registry.

A stream study feeds its estimator one frame at a time, in increasing frame order (indices may be
skipped: a frame without observations), and reads the estimate back::

    est = make_stream_estimator("stereo-isam2", calibration, sigma=1.0)
    for k in frames:
        est.add_frame(k, ...)          # the stream's own inputs after the frame index
        R_k, t_k = est.pose(k)         # causal: frame k as estimated right after it was added
    R, t = est.trajectory()            # the final (smoothed) estimate of every frame added

:data:`STREAM_ESTIMATORS` maps names to classes; each class declares its keyword options in
``OPTIONS`` (name -> one-line description), which :func:`make_stream_estimator` checks.  Adding an
estimator is its module and one line here.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import InputError
from .stereo import StereoISAM2
from .stream_fixed_lag import StereoFixedLag, VisualInertialFixedLag
from .vio import VisualInertialISAM2

__all__ = ["StreamEstimator", "STREAM_ESTIMATORS", "make_stream_estimator", "stream_estimator_options"]


@runtime_checkable
class StreamEstimator(Protocol):
    """What a stream study needs of its estimator.

    Attributes
    ----------
    failed : bool
        Whether the estimator gave up (a study then scores the run as failed instead of reading
        its poses); an estimator that raises on failure keeps it False.
    landmarks : int
        Landmarks in the estimate now (a diagnostic of what selection fed it).
    """

    failed: bool
    landmarks: int

    def add_frame(self, frame: int, *args, **kwargs) -> None:
        """Add frame ``frame`` (larger than every frame added before) and its stream-specific inputs.

        Parameters
        ----------
        frame : int
            The new frame's index, larger than every frame added before (indices may be skipped).
        *args
            The stream's own inputs of the frame (a stereo stream: pose guess, motion and kept
            observations; see :meth:`netfeat.estimation.stereo.StereoISAM2.add_frame`).
        **kwargs
            The same, by keyword.
        """
        ...

    def pose(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(R (3, 3), t (3,))`` of frame ``k`` as estimated right after frame ``k`` was added (causal).

        Parameters
        ----------
        k : int
            A frame added before.

        Returns
        -------
        R : (3, 3) float array
            The camera's rotation in the world (world-from-camera).
        t : (3,) float array
            The camera's position in the world.
        """
        ...

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """``(R (K, 3, 3), t (K, 3))``: the final (smoothed) estimate of every frame added, in frame order."""
        ...


#: Stream estimator name -> class (each declares ``OPTIONS``: keyword option -> description).
STREAM_ESTIMATORS: dict[str, type] = {
    "stereo-isam2": StereoISAM2,
    "stereo-fixed-lag": StereoFixedLag,
    "vio-isam2": VisualInertialISAM2,
    "vio-fixed-lag": VisualInertialFixedLag,
}


def stream_estimator_options(name: str) -> dict[str, str]:
    """The keyword options a registered stream estimator declares, ``{option: description}``."""
    if name not in STREAM_ESTIMATORS:
        raise InputError(f"Unknown stream estimator {name!r}; choose one of: {', '.join(STREAM_ESTIMATORS)}.")
    return dict(getattr(STREAM_ESTIMATORS[name], "OPTIONS", {}))


def make_stream_estimator(name: str, *args: Any, **options: Any) -> StreamEstimator:
    """A registered stream estimator: ``STREAM_ESTIMATORS[name](*args, **options)``, its options checked.

    ``args`` are what the stream gives every estimator of its kind (a stereo calibration);
    ``options`` must be among the class's declared ``OPTIONS``.

    Parameters
    ----------
    name : str
        A name of :data:`STREAM_ESTIMATORS`.
    *args
        What the stream gives every estimator of its kind.
    **options
        The estimator's declared options.

    Returns
    -------
    StreamEstimator
        The estimator.

    Raises
    ------
    InputError
        For an unknown name or option.

    Examples
    --------
    >>> sorted(stream_estimator_options("stereo-isam2"))
    ['sigma']
    >>> make_stream_estimator("stereo-isam2", None, gain=2)
    Traceback (most recent call last):
    ...
    netfeat.errors.InputError: Stream estimator 'stereo-isam2' has no option 'gain'; its options: sigma.
    """
    declared = stream_estimator_options(name)
    unknown = sorted(set(options) - set(declared))
    if unknown:
        raise InputError(f"Stream estimator {name!r} has no option {unknown[0]!r}; its options: "
                         f"{', '.join(declared) or 'none'}.")
    return STREAM_ESTIMATORS[name](*args, **options)
