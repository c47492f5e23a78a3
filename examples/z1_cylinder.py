"""A Unitree Z1 slides its tool back and forth along the top of a pipe at 3 N."""

from __future__ import annotations

from _common import finish, parser

from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec


def main() -> None:
    args = parser(__doc__, duration=10.0).parse_args()
    spec = load_spec(SCENARIO_FILES["z1-cylinder"])  # gains with units are in the file
    finish(build_scenario(spec, t_end=args.duration), args)


if __name__ == "__main__":
    main()
