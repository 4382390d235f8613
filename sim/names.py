"""Every MJCF name the Python code uses, spelled once (``models/*.xml`` is the other spelling).

Joint names equal their position-actuator names; ``ACTUATED_JOINTS`` is the actuator order, so a
reference posture is a vector in that order (rad).
"""

from __future__ import annotations

SCENE_FILE = "scene.xml"

# Bodies.
PELVIS = "pelvis"
PELVIS_TARGET = "pelvis_target"
THORAX = "thorax"
HEAD = "head"
ROOT_JOINT = "root"
PELVIS_WELD = "pelvis_drive"

# The chest IMU site and its sensors.
IMU_SITE = "imu"
SENSOR_QUAT = "imu_quat"
SENSOR_GYRO = "imu_gyro"
SENSOR_ACC = "imu_acc"
SENSOR_MAG = "imu_mag"
SENSOR_POS = "imu_pos"

# The IMU sites by recording site name (``sim.world.SENSOR_SITES``): the chest's is in the MJCF;
# the waist's (a belt IMU on the pelvis, as SisFall's device) is added by ``sim.world.build_spec``
# when asked, its sensors named like the chest's with the site's name in front.
WAIST_IMU_SITE = "waist_imu"
SITE_OF: dict[str, str] = {"chest": IMU_SITE, "waist": WAIST_IMU_SITE}
RECORDING_SITES: tuple[str, ...] = ("chest", "waist", "both")
"""``sim.recording.record``'s ``site``: the chest IMU (default), the waist IMU, or both."""


def sensor_name(site: str, signal: str) -> str:
    """The MJCF sensor of ``signal`` (``quat``, ``gyro``, ``acc``, ``mag``, ``pos``) at the IMU
    site ``site`` (a key of ``SITE_OF``): ``imu_gyro`` for the chest, ``waist_imu_gyro``..."""
    return f"{SITE_OF[site]}_{signal}"

# Actuated joints (= actuators), in actuator order.
LUMBAR_ROTATION = "lumbar_rotation"
LUMBAR_FLEXION = "lumbar_flexion"
LUMBAR_LATERAL = "lumbar_lateral"
NECK_FLEXION = "neck_flexion"
SIDES = ("left", "right")
ARM_JOINTS = ("shoulder_flexion", "shoulder_abduction", "elbow")
LEG_JOINTS = ("hip_flexion", "hip_abduction", "knee", "ankle")

ACTUATED_JOINTS: tuple[str, ...] = (
    LUMBAR_ROTATION,
    LUMBAR_FLEXION,
    LUMBAR_LATERAL,
    NECK_FLEXION,
    *(f"{side}_{j}" for side in SIDES for j in ARM_JOINTS),
    *(f"{side}_{j}" for side in SIDES for j in LEG_JOINTS),
)


def side_joint(side: str, joint: str) -> str:
    """The name of a left/right joint, e.g. ``side_joint("left", "knee") == "left_knee"``."""
    return f"{side}_{joint}"


# The feet's contact geoms (left, right): a slip lowers one's friction (sim.perturb).
FOOT_GEOMS: tuple[str, str] = ("left_foot", "right_foot")

# Bodies whose masses scale with the participant (the de Leva segments; see models/README.md).
SEGMENT_BODIES: dict[str, tuple[str, ...]] = {
    "pelvis": (PELVIS,),
    "thorax": (THORAX,),
    "head": (HEAD,),
    "upper_arm": ("left_upper_arm", "right_upper_arm"),
    "forearm_hand": ("left_forearm", "right_forearm"),
    "thigh": ("left_thigh", "right_thigh"),
    "shank": ("left_shank", "right_shank"),
    "foot": ("left_foot", "right_foot"),
}

# Room geoms (``models/rooms.xml``).
FLOOR = "floor"
MATTRESS = "mattress"
BED_FRAME = "bed_frame"
TOILET_SEAT = "toilet_seat"
TOILET_BOWL = "toilet_bowl"
DOOR_WALLS = ("wall_door_west", "wall_door_east")
SUPPORT_SURFACES: tuple[str, ...] = (FLOOR, MATTRESS, BED_FRAME, TOILET_SEAT, TOILET_BOWL)
