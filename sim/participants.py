"""The five synthetic participants and the anthropometry that scales the humanoid to each.

Segment mass fractions are de Leva (1996, J. Biomech. 29:1223, Table 4, adjusted Zatsiorsky-
Seluyanov values); segment lengths are proportional to height, as in Winter (2009, *Biomechanics
and Motor Control of Human Movement*, Fig. 4.1, after Drillis and Contini). ``models/humanoid.xml``
is drawn for the reference participant (``REFERENCE_HEIGHT_M``); ``sim.world`` scales every length
by ``height_m / REFERENCE_HEIGHT_M`` and sets every segment's mass to its fraction of ``mass_kg``.

The PSM's physical parameters (paper, Table I) are derived the same way:

* ``m_b`` (kg), the upper-body mass of the pendulum = the mass of our ``thorax`` body, de Leva's
  upper + middle trunk (UPT + MPT: 32.29 % male, 30.10 % female of body mass);
* ``l_b`` (m), the distance from the lumbar joint to the chest IMU = 0.20 m x height / 1.75 m;
* ``r_b`` (m), the radius of the PSM's upper-body cylinder = 0.25 m x height / 1.75 m.

``l_b`` and ``r_b`` are Table I's values for the paper's participant, whose height the paper does
not give; we take it to be the reference 1.75 m and scale by geometric similarity. The default
participant ``p1`` carries Table I's values exactly (20 kg, 0.2 m, 0.25 m); its 62 kg body mass is
the one for which de Leva's male fraction gives 20.0 kg (20.02 kg).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

REFERENCE_HEIGHT_M: float = 1.75
TABLE_I_L_B_M: float = 0.20
TABLE_I_R_B_M: float = 0.25

# de Leva (1996) Table 4: segment mass, % of body mass. Bilateral segments are per side.
# "pelvis" is the lower trunk (LPT), "thorax" UPT + MPT, "head" head + neck, hands join forearms.
SEGMENT_MASS_FRACTION: dict[str, dict[str, float]] = {
    "male": {
        "pelvis": 0.1117, "thorax": 0.1596 + 0.1633, "head": 0.0694, "upper_arm": 0.0271,
        "forearm_hand": 0.0162 + 0.0061, "thigh": 0.1416, "shank": 0.0433, "foot": 0.0137,
    },
    "female": {
        "pelvis": 0.1247, "thorax": 0.1545 + 0.1465, "head": 0.0668, "upper_arm": 0.0255,
        "forearm_hand": 0.0138 + 0.0056, "thigh": 0.1478, "shank": 0.0481, "foot": 0.0129,
    },
}


@dataclass(frozen=True)
class Participant:
    """One synthetic participant.

    Attributes:
        id: short name (``p1`` ... ``p5``).
        description: one line for tables.
        sex: ``"male"`` or ``"female"`` (selects the de Leva mass fractions).
        height_m: standing height, m.
        mass_kg: body mass, kg.
        m_b: upper-body (thorax) mass, kg (Table I).
        l_b: lumbar joint to chest IMU, m (Table I).
        r_b: radius of the PSM's upper-body cylinder, m (Table I).
        tempo: multiplies every segment duration (< 1 is quicker than the speed preset).
    """

    id: str
    description: str
    sex: str
    height_m: float
    mass_kg: float
    m_b: float
    l_b: float
    r_b: float
    tempo: float

    @property
    def length_scale(self) -> float:
        """Factor on every length of ``models/humanoid.xml`` (reference height 1.75 m)."""
        return self.height_m / REFERENCE_HEIGHT_M

    def segment_mass_kg(self, segment: str) -> float:
        """Mass of one body of ``segment`` (a key of ``SEGMENT_MASS_FRACTION``), kg.

        The thorax is ``m_b`` itself, so the model's pendulum mass is the PSM's exactly.
        """
        if segment == "thorax":
            return self.m_b
        return SEGMENT_MASS_FRACTION[self.sex][segment] * self.mass_kg

    def to_dict(self) -> dict:
        return asdict(self)


def derive_participant(
    id: str, description: str, *, sex: str, height_m: float, mass_kg: float, tempo: float
) -> Participant:
    """A participant whose ``m_b``, ``l_b``, ``r_b`` come from the anthropometric rules above."""
    if sex not in SEGMENT_MASS_FRACTION:
        raise ValueError(f"sex must be one of {sorted(SEGMENT_MASS_FRACTION)}, got {sex!r}")
    scale = height_m / REFERENCE_HEIGHT_M
    return Participant(
        id=id,
        description=description,
        sex=sex,
        height_m=height_m,
        mass_kg=mass_kg,
        m_b=SEGMENT_MASS_FRACTION[sex]["thorax"] * mass_kg,
        l_b=TABLE_I_L_B_M * scale,
        r_b=TABLE_I_R_B_M * scale,
        tempo=tempo,
    )


PARTICIPANTS: dict[str, Participant] = {
    p.id: p
    for p in (
        Participant(
            id="p1", description="default: the paper's Table I participant", sex="male",
            height_m=1.75, mass_kg=62.0, m_b=20.0, l_b=TABLE_I_L_B_M, r_b=TABLE_I_R_B_M,
            tempo=1.0,
        ),
        derive_participant("p2", "tall and heavy", sex="male", height_m=1.83, mass_kg=80.0,
                           tempo=1.05),
        derive_participant("p3", "small, light and quick (like the paper's subject 3)",
                           sex="female", height_m=1.55, mass_kg=46.0, tempo=0.8),
        derive_participant("p4", "average woman", sex="female", height_m=1.64, mass_kg=57.0,
                           tempo=1.0),
        derive_participant("p5", "average man", sex="male", height_m=1.71, mass_kg=69.0,
                           tempo=0.95),
    )
}
DEFAULT_PARTICIPANT = "p1"


def get_participant(participant_id: str) -> Participant:
    """The preset named ``participant_id``; a one-line error names the allowed ids."""
    try:
        return PARTICIPANTS[participant_id]
    except KeyError:
        raise ValueError(
            f"participant must be one of {', '.join(PARTICIPANTS)}; got {participant_id!r}"
        ) from None
