"""Umbra's own exception types: each message is written for the person using the tool."""


class UmbraError(Exception):
    """Base class of every error that Umbra raises on purpose."""


class DegenerateInputError(UmbraError):
    """The input has no usable geometry (no faces, zero extent, NaN coordinates...)."""


class NotPlanarError(UmbraError):
    """A mesh that must be a plane is not flat."""


class LightPlacementError(UmbraError):
    """The light is where the method cannot work (behind the plane, on its horizon...)."""


class NonFiniteError(DegenerateInputError):
    """Coordinates or a transform hold NaN or infinity."""


class SingularTransformError(DegenerateInputError):
    """An object's transform flattens space (a zero scale on some axis), so its normals
    and inverse do not exist."""


class EmptyReferenceError(UmbraError):
    """The Cycles reference has nothing to score a method against."""


class CameraPlacementError(UmbraError):
    """The camera is where the method cannot draw from (inside a closed mesh...)."""
