"""What the controller flies on: the navigation block (``N_*`` in
:mod:`mavhexa.core.flight.layout`), in the kin block's order (position and velocity NED, the
attitude quaternion body to NED, Euler angles, body rates FRD, Euler rates, and the trig of the
attitude).

The plant's truth (the kin block) is what the environment, the statistics and ``signals()``
read; the guidance and the control laws read the navigation block alone.
"""

from __future__ import annotations

from mavhexa.core.flight.jit import kernel
from mavhexa.core.flight.layout import K_TRIG, N_TRIG, S_KIN, S_NAV


@kernel
def view_truth(st):
    """The navigation block from the truth (the kin block): the controller flies on the true
    state."""
    for i in range(19):
        st[S_NAV + i] = st[S_KIN + i]
    for i in range(7):
        st[N_TRIG + i] = st[K_TRIG + i]
