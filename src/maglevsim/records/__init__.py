"""Records from a test rig or a vehicle: one record type, one loader, mapping files, file stores.

:class:`Record` is the checked record every consumer takes (validation, identification,
guideway monitoring); :func:`load_record` reads it from CSV, MATLAB ``.mat`` (v5 and v7.3) or
HDF5, through a mapping file (:class:`RecordMap`) where the names or units are not the project's.
"""

from .channels import CHANNEL_KINDS, CHANNELS, unit_of
from .mapping import ChannelSource, RecordMap
from .record import Record, load_record, read_measured

__all__ = ["CHANNELS", "CHANNEL_KINDS", "unit_of", "ChannelSource", "RecordMap", "Record",
           "load_record", "read_measured"]
