"""Identification from measured data: records, excitation signals, frequency responses
with coherence and their variance, closed-loop estimates, the ISO 14839-3 rating from a
measurement, and model fits (rational transfer functions, subspace state space).

The package knows no machine: it works on records and arrays in SI units. The methods,
the file conventions and the tolerances are in ``docs/identification.md``.
"""

from magbearing.identify.errors import IdentifyError, RecordError
from magbearing.identify.records import Channel, Record, RecordIssue, load_record, record_from_arrays

__all__ = ["Channel", "IdentifyError", "Record", "RecordError", "RecordIssue", "load_record",
           "record_from_arrays"]
