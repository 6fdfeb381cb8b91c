"""Files written whole or not at all (kept here for the commissioning modules that import it; the
helpers live in the lowest layer, ``harness.fmi.files``, since FMU files are written that way too)."""
from ..fmi.files import replacing, write_atomic

__all__ = ["replacing", "write_atomic"]
