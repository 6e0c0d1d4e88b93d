"""homie-certs: the CA signs what it issues, names the hosts, and refuses to clobber itself."""

import ipaddress
import stat

import pytest

x509 = pytest.importorskip("cryptography.x509", reason="needs the security extra")

from homie_certs.ca import CertError, init_ca, issue  # noqa: E402
from homie_certs.cli import main  # noqa: E402


def test_issued_certificate_is_signed_by_the_ca_and_names_its_hosts(tmp_path):
    ca = init_ca(tmp_path)
    made = issue(tmp_path, "robot-g1a", ["robot.local", "10.0.0.2"])
    cert = x509.load_pem_x509_certificate(made.cert.read_bytes())
    ca_cert = x509.load_pem_x509_certificate(ca.cert.read_bytes())
    cert.verify_directly_issued_by(ca_cert)  # raises if not
    assert cert.subject.get_attributes_for_oid(x509.NameOID.COMMON_NAME)[0].value == "robot-g1a"
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.DNSName) == ["robot.local"]
    assert san.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address("10.0.0.2")]
    assert stat.S_IMODE(made.key.stat().st_mode) == 0o600 and stat.S_IMODE(ca.key.stat().st_mode) == 0o600


def test_refusals_say_what_to_do(tmp_path, capsys):
    with pytest.raises(CertError, match="homie-certs init"):
        issue(tmp_path, "cockpit-a")
    init_ca(tmp_path)
    with pytest.raises(CertError, match="already holds a CA"):
        init_ca(tmp_path)
    assert main(["issue", str(tmp_path), "a/b"]) == 2
    assert "bad name" in capsys.readouterr().err
    assert main(["issue", str(tmp_path), "cockpit-a"]) == 0 and (tmp_path / "cockpit-a.pem").exists()
