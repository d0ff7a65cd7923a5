"""The vibration conditions the classifier knows, and how they group into mechanisms.

The ten class names are those of the scenario library: the paper's nine conditions
(Table 2) plus a normal one.  ``UNKNOWN`` is not a class the bank trains; it is the answer for a
window that is out of distribution (a sensor fault or a condition never trained).
"""

from __future__ import annotations

#: Every class the scenario library can label, in the order used for reports and arrays.
CLASSES: tuple[str, ...] = (
    "SS-H", "SS-M", "SS-L",
    "BB-H", "BB-M", "BB-L",
    "WH-H", "WH-M", "WH-L",
    "NORMAL",
)

#: The answer for an out-of-distribution window.
UNKNOWN = "UNKNOWN"

#: Mechanism of each class: stick-slip, bit bounce, whirl or normal drilling.
MECHANISM: dict[str, str] = {label: label.split("-")[0] for label in CLASSES}


def mechanism_of(label: str) -> str:
    """Return the mechanism (``SS``, ``BB``, ``WH``, ``NORMAL`` or ``UNKNOWN``) of a label."""
    if label == UNKNOWN:
        return UNKNOWN
    return MECHANISM[label]


def check_label(label: str, where: str) -> str:
    """Return ``label`` if it is one of :data:`CLASSES`, else raise ValueError naming ``where``."""
    if label not in CLASSES:
        raise ValueError(f"{where}: unknown class label {label!r}; expected one of {', '.join(CLASSES)}")
    return label


#: Words for the parts of a class name, for what a user reads (reports, terminal lines).
MECHANISM_WORDS = {"SS": "stick-slip", "BB": "bit bounce", "WH": "whirl", "NORMAL": "normal drilling",
                   UNKNOWN: "out of distribution"}
SEVERITY_WORDS = {"H": "high", "M": "medium", "L": "low"}


def spelled_out(label: str) -> str:
    """The label with its meaning: ``BB-M: bit bounce, medium``, ``NORMAL: normal drilling``."""
    mechanism, _, severity = label.partition("-")
    words = MECHANISM_WORDS.get(mechanism)
    if words is None:
        return label
    return f"{label}: {words}" + (f", {SEVERITY_WORDS[severity]}" if severity in SEVERITY_WORDS else "")
