"""
ROS 2 parameter values (rcl_interfaces/ParameterValue) as plain Python values.

Pure Python over the message's fields: the launcher's record of changes, a bag's and the live
view read a ParameterValue the same way.
"""
from __future__ import annotations

# rcl_interfaces/msg/ParameterType
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, \
    STRING_ARRAY = range(10)
FIELDS = {BOOL: "bool_value", INTEGER: "integer_value", DOUBLE: "double_value",
          STRING: "string_value", BYTE_ARRAY: "byte_array_value", BOOL_ARRAY: "bool_array_value",
          INTEGER_ARRAY: "integer_array_value", DOUBLE_ARRAY: "double_array_value",
          STRING_ARRAY: "string_array_value"}


def native_value(value) -> object:
    """Return the Python value of an rcl_interfaces/ParameterValue (None when not set)."""
    field = FIELDS.get(value.type)
    if field is None:
        return None
    native = getattr(value, field)
    if value.type == BYTE_ARRAY:
        return bytes(b if isinstance(b, int) else ord(b) for b in native)
    if value.type in (BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY):
        return list(native)
    return native
