"""A calibration file that is JSON but not a calibration is one clear error, for every device."""

from __future__ import annotations

import pytest

from homie_cockpit.devices.dynamixel import calibration as exo
from homie_cockpit.devices.gloves import calibration as gloves
from homie_cockpit.devices.pedals import calibration as pedals

LOADERS = [(exo.load, exo.CalibrationError), (gloves.load, gloves.GloveCalibrationError),
           (pedals.load, pedals.PedalCalibrationError)]


@pytest.mark.parametrize("text", ["null", '"a string"', "[]", "42", "{not json"])
@pytest.mark.parametrize("load, error", LOADERS)
def test_not_a_calibration(tmp_path, load, error, text):
    path = tmp_path / "cal.json"
    path.write_text(text)
    with pytest.raises(error, match=str(path)):
        load(path)
