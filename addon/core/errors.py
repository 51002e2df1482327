"""Umbra's own exception types: each message is written for the person using the tool."""


class UmbraError(Exception):
    """Base class of every error that Umbra raises on purpose."""


class DegenerateInputError(UmbraError):
    """The input has no usable geometry (no faces, zero extent, NaN coordinates...)."""


class NotPlanarError(UmbraError):
    """A mesh that must be a plane is not flat."""


class LightPlacementError(UmbraError):
    """The light is where the method cannot work (behind the plane, on its horizon...)."""
