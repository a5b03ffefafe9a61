"""Pixel <-> physical coordinates of a laser-sheet camera: image rows go down, z goes up from the bottom."""

import json
from dataclasses import asdict, dataclass

from bedarmor.errors import InputError

MIN_GRAIN_PIXELS = 6.0  # a small grain narrower than this (in px) cannot be located to sub-pixel accuracy


@dataclass(frozen=True)
class Calibration:
    """px_per_mm: image scale; bottom_row: the row (px, may be fractional) of the channel bottom z = 0;
    x0: the streamwise position [m] of column 0."""

    px_per_mm: float
    bottom_row: float
    x0: float = 0.0

    @property
    def px_per_m(self):
        return self.px_per_mm * 1e3

    def to_metres(self, column, row):
        """(x, z) [m] of pixel coordinates (column, row); pixel centres are at integers."""
        return self.x0 + column / self.px_per_m, (self.bottom_row - row) / self.px_per_m

    def to_pixels(self, x, z):
        """(column, row) of physical coordinates (x, z) [m]."""
        return (x - self.x0) * self.px_per_m, self.bottom_row - z * self.px_per_m

    def check(self, d_small):
        """Refuse a scale at which small grains (diameter d_small [m]) span fewer than MIN_GRAIN_PIXELS, and a
        channel bottom above the image."""
        if not self.px_per_mm > 0:
            raise InputError(f"the calibration px_per_mm must be positive (got {self.px_per_mm}).")
        self.check_bottom_row()
        width = d_small * self.px_per_m
        if width < MIN_GRAIN_PIXELS:
            raise InputError(
                f"at {self.px_per_mm:g} px/mm a small grain spans {width:.1f} px; at least "
                f"{MIN_GRAIN_PIXELS:g} px are needed."
            )
        return self

    def check_bottom_row(self):
        """Refuse a channel bottom above the image's first row (every z < 0) or not finite."""
        if not -0.5 <= self.bottom_row < float("inf"):
            raise InputError(
                f"the channel bottom's row (--bottom-row {self.bottom_row:g}) must be a finite row at or "
                "below the image's first (rows count down from 0 at the top; above it every grain would lie "
                "below the bottom, z < 0)."
            )
        return self

    def as_dict(self):
        return asdict(self)

    @classmethod
    def from_attrs(cls, attrs):
        """The calibration an `images detect` table records in its attrs (None when it has none)."""
        return cls(**json.loads(attrs["calibration"])) if "calibration" in attrs else None
