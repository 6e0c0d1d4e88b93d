"""`homie-certs fleet`: the fleet file's checks and the grants its access list makes."""

from __future__ import annotations

import pytest

from homie_certs.fleet import FleetError, access_control, load_fleet


def write(tmp_path, text):
    path = tmp_path / "fleet.toml"
    path.write_text(text)
    return path


def test_grants_follow_the_file(tmp_path):
    fleet = load_fleet(write(tmp_path, 'robots = ["g1a", "g1b"]\n[operators.alice]\ndrive = ["g1a"]\nwatch = ["g1b"]\n'
                                       '[cameras.cam-a]\nrobot = "g1a"\n'))
    acl = access_control(fleet)
    grants = {p["subjects"][0]: set(p["rules"]) for p in acl["policies"]}
    assert {"g1a-drive-in", "g1a-drive-query", "g1a-watch", "g1b-watch"} <= grants["alice"]
    assert not {"g1b-drive-in", "g1b-drive-query", "g1b-drive-token"} & grants["alice"]
    assert grants["cam-a"] == {"declare", "g1a-film", "g1a-film-token"}
    assert "g1a-robot-in" in grants["robot-g1a"] and "g1b-robot-in" not in grants["robot-g1a"]
    assert acl["default_permission"] == "deny"
    assert {s["id"]: s["cert_common_names"] for s in acl["subjects"]}["alice"] == ["alice"]


@pytest.mark.parametrize("text, message", [
    ("robots = []", "no robots"),
    ('robots = ["g1a"]\n[operators.alice]\ndrive = ["g1z"]', "names robot 'g1z'"),
    ('robots = ["g1a"]\n[cameras.c]\nrobot = "g1b"', "camera c needs robot"),
    ('robots = ["g1a"]\n[operators.robot-g1a]\nwatch = ["g1a"]', "used twice"),
    ('robots = ["g1a"', "fleet.toml"),
])
def test_a_bad_fleet_file_says_what(tmp_path, text, message):
    with pytest.raises(FleetError, match=message):
        load_fleet(write(tmp_path, text))
