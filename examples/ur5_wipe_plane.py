"""A UR5 wipes a circle on a table at a constant 10 N normal force (the `ur5-plane` scenario)."""

from __future__ import annotations

from _common import finish, parser

from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec


def main() -> None:
    args = parser(__doc__, duration=10.0).parse_args()
    # gains [1/s, N·m·s/rad, N·m, -] and the path [m, s] are in the file, with their units
    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    finish(build_scenario(spec, t_end=args.duration), args)


if __name__ == "__main__":
    main()
