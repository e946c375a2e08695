"""What the loop's vector ports carry besides numbers: status codes and yes/no flags.

Drake's vector ports carry floats, so a yes/no signal (a marker's ``valid`` flag, the
recorder's ``recorded``) is :data:`YES` or :data:`NO`, and a status is one of the codes of
:data:`STATUS`. Read them with :func:`is_yes` and :func:`yes_flags`, never by comparing floats
in place.
"""

import numpy as np

#: A yes/no signal's values on a vector port.
YES = 1.0
NO = 0.0

#: Codes of the ``status`` ports (the estimator's, every controller's and the precision
#: stage's).
STATUS = {"ok": 0.0, "waiting_for_desired_image": 1.0, "features_lost": 2.0,
          "degenerate": 3.0}


def is_yes(value):
    """Whether a yes/no signal's value is :data:`YES` (anything above the midpoint)."""
    return bool(value > 0.5 * (YES + NO))


def yes_flags(values):
    """A boolean array of yes/no signal values, such as the ``valid`` flags."""
    return np.asarray(values) > 0.5 * (YES + NO)


def all_yes(values):
    """Whether every one of the yes/no signal values (a 1-D array or a sequence) is
    :data:`YES`: ``yes_flags(values).all()``, in plain Python for the loop's few flags a frame
    (numpy's compare and reduce cost more than the test)."""
    mid = 0.5 * (YES + NO)
    return all(value > mid for value in (values.tolist() if hasattr(values, "tolist")
                                          else values))


def count_yes(values):
    """How many of the yes/no signal values are :data:`YES`: ``yes_flags(values).sum()``, in
    plain Python as :func:`all_yes`."""
    mid = 0.5 * (YES + NO)
    return sum(value > mid for value in (values.tolist() if hasattr(values, "tolist")
                                          else values))


def status_name(code):
    """The :data:`STATUS` name of a code."""
    for name, value in STATUS.items():
        if value == code:
            return name
    raise ValueError(f"unknown status code {code!r}")
