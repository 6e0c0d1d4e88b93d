"""Build a `RigInput` from a rig config (real devices, stored calibrations) or an emulated rig."""

from __future__ import annotations

from homie_cockpit.devices.dynamixel import calibration as exo_cal
from homie_cockpit.devices.dynamixel.angles import AngleMap
from homie_cockpit.devices.dynamixel.errors import ExoError
from homie_cockpit.devices.dynamixel.exo import ExoArms, ExoConfig
from homie_cockpit.devices.gloves import calibration as glove_cal
from homie_cockpit.devices.gloves.gloves import Gloves, GlovesConfig
from homie_cockpit.devices.gloves.retarget import HandProfileError, load_hand
from homie_cockpit.devices.pedals import calibration as pedal_cal
from homie_cockpit.devices.pedals.pedals import PedalBoxConfig, Pedals
from homie_cockpit.devices.rig.config import RigConfig, RigConfigError, device_key
from homie_cockpit.devices.rig.emulated import EmulatedRig
from homie_cockpit.devices.rig.input import RigInput
from homie_drive.frame import InputError
from homie_common.profiles import RobotProfile


def exo_config(ports: tuple[str, ...], baud: int, serial: str | None) -> ExoConfig:
    if len(ports) == 1:
        return ExoConfig.one_bus(ports[0], baud=baud, serial=serial)
    if len(ports) == 2:
        return ExoConfig.two_buses(ports[0], ports[1], baud=baud, serial=serial)
    raise InputError(f"the exoskeleton takes one or two ports, got {len(ports)}")


def from_config(config: RigConfig, profile: RobotProfile) -> RigInput:
    """Every configured device with its stored calibration; raises InputError naming what is missing."""
    d = config.calibration_dir
    try:
        exo = None
        if config.exo is not None:
            cfg = exo_config(config.exo.ports, config.exo.baud, config.exo.serial)
            exo = ExoArms(cfg, exo_cal.load_for(ExoArms(cfg), d).angle_map())
        gloves = hand = None
        if config.gloves is not None:
            g = config.gloves
            left = glove_cal.load(glove_cal.calibration_path("left", device_key(g.left, g.left_serial, "left glove"), d))
            right = glove_cal.load(glove_cal.calibration_path("right", device_key(g.right, g.right_serial, "right glove"), d))
            gloves = Gloves(GlovesConfig(g.left, g.right, g.baud), left, right)
            hand = load_hand(g.hand)
        pedals = None
        if config.pedals is not None:
            p = config.pedals
            cal = pedal_cal.load(pedal_cal.calibration_path(device_key(p.port, p.serial, "pedal box"), d))
            pedals = Pedals(PedalBoxConfig(p.port, p.baud), cal, profile.loco)
    except (ExoError, RigConfigError, HandProfileError, glove_cal.GloveCalibrationError,
            pedal_cal.PedalCalibrationError) as e:
        raise InputError(str(e)) from None
    if exo is None and gloves is None and pedals is None:
        raise InputError("the rig config names no device ([exo], [gloves], [pedals])")
    return RigInput(profile, exo, gloves, hand, pedals)


def from_emulated(rig: EmulatedRig, profile: RobotProfile, hand: str = "dex3_1", stop_on_close: bool = True) -> RigInput:
    """The cockpit against a started `EmulatedRig`, with its devices' factory calibrations."""
    paths = rig.paths()
    exo = ExoArms(ExoConfig.one_bus(paths["exo"], baud=rig.config.exo_baud, serial="emulated"), AngleMap.identity())
    cals = rig.glove_calibrations()
    gloves = Gloves(GlovesConfig(paths["glove_left"], paths["glove_right"]), cals["left"], cals["right"])
    pedals = Pedals(PedalBoxConfig(paths["pedals"]), rig.pedal_calibration(), profile.loco)
    try:
        hand_profile = load_hand(hand)
    except HandProfileError as e:
        raise InputError(str(e)) from None
    return RigInput(profile, exo, gloves, hand_profile, pedals, on_close=rig.stop if stop_on_close else None)
