"""The IDL type the dds transport sends; imported only by that transport (needs cyclonedds).

Kept in its own module and without `from __future__ import annotations`: cyclonedds resolves string
annotations such as "sequence[float64]" against the module's globals, so a struct defined inside a
function (with names imported locally) cannot be resolved.
"""
from dataclasses import dataclass

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, sequence


@dataclass
class PackedMessage(IdlStruct, typename="stridelab.sdk.PackedMessage"):
    """One message packed by its to_array (the layouts are in messages.py)."""

    data: sequence[float64]
