"""The two simulator fidelities and the physics step each uses by default (docs/architecture.md, Fidelity profiles).

``paper``: the paper's penalty contact and SEA motors, RK4 stages at 62.5 µs (``body.physics.PROFILES`` says why not
the original's 125 µs). ``fast``: cheaper physics, one 1 ms step per controller tick. A parameter set records the step
it was made under (``ControllerParams.physics_step``), so that loading it under another default can say so.
"""

from __future__ import annotations

FIDELITIES: tuple[str, ...] = ("paper", "fast")

DEFAULT_PHYSICS_STEP: dict[str, float] = {"paper": 62.5e-6, "fast": 1e-3}
"""Default physics step [s] per fidelity (``body.physics.PROFILES`` uses these)."""
