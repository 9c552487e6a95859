"""Parameter descriptors shared by the Causeway nodes (the policy node, the xArm driver).

Every parameter of these nodes is read once, at start, so each is read-only (a later change would
not apply); a numeric one may carry an inclusive range, which rclpy checks when the parameter is
declared: a value outside stops the node at start with the parameter's name and range.
"""

from __future__ import annotations

from collections.abc import Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


def read_only_descriptor(name: str, default, text: str,
                         bounds: Mapping[str, tuple[float, float]]) -> ParameterDescriptor:
    """A read-only descriptor with the range ``bounds[name]`` (if any): a floating-point range for
    a float default, an integer range otherwise."""
    d = ParameterDescriptor(description=text, read_only=True)
    if name in bounds:
        lo, hi = bounds[name]
        if isinstance(default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        else:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        d.additional_constraints = f"{lo} <= {name} <= {hi}"
    return d
