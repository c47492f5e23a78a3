"""A Panda with its fingers locked runs its hand along a circle on a sphere at 5 N."""

from __future__ import annotations

from _common import finish, parser

from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec


def main() -> None:
    args = parser(__doc__, duration=10.0).parse_args()
    spec = load_spec(SCENARIO_FILES["panda-sphere"])  # gains sized for the run, see the file
    spec["controller"]["approach_speed"] = 0.005  # m/s toward the sphere if contact is lost
    finish(build_scenario(spec, t_end=args.duration), args)


if __name__ == "__main__":
    main()
