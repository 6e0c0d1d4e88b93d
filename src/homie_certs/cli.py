"""`homie-certs init DIR | issue DIR NAME [--host H ...] | fleet FLEET.toml --out DIR`: the lab's CA,
its certificates, and a fleet's router access list (homie_certs.fleet)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="homie-certs", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    i = sub.add_parser("init", help="create ca.pem and ca.key")
    i.add_argument("dir", type=Path)
    s = sub.add_parser("issue", help="a certificate for a robot or a cockpit, signed by the CA in DIR")
    s.add_argument("dir", type=Path)
    s.add_argument("name", help="its identity (certificate common name), e.g. robot-g1a or cockpit-alice")
    s.add_argument("--host", action="append", default=[],
                   help="a DNS name or IP address cockpits dial it by (robots; repeatable)")
    f = sub.add_parser("fleet", help="every certificate of a fleet file, the router's access list, each client's config")
    f.add_argument("fleet", type=Path, help="the fleet file (TOML: router, robots, operators, cameras)")
    f.add_argument("--out", type=Path, required=True, help="where the certificates and configs go (the CA is kept)")
    args = p.parse_args(argv)
    try:
        from homie_certs.ca import CertError, init_ca, issue
    except ImportError as exc:
        print(f"homie-certs: needs the 'cryptography' package ({exc}): pip install 'homie[security]'", file=sys.stderr)
        return 2
    if args.cmd == "fleet":
        from homie_certs.fleet import FleetError, load_fleet, make_fleet

        try:
            written = make_fleet(load_fleet(args.fleet), args.out)
        except (CertError, FleetError) as exc:
            print(f"homie-certs: error: {exc}", file=sys.stderr)
            return 2
        for path in written:
            print(f"wrote {path}")
        print(f"start the router with: homie-router --zenoh-config {args.out / 'router.json5'}; give each machine "
              "ca.pem, its own .pem, .key and .json5 (never ca.key)")
        return 0
    try:
        made = init_ca(args.dir) if args.cmd == "init" else issue(args.dir, args.name, args.host)
    except CertError as exc:
        print(f"homie-certs: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {made.cert} and {made.key} (keep the key private)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
