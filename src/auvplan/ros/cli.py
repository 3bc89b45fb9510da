"""`auvplan ros-adapter`: the mission adapter as a ROS 1 node.

`register(app)` adds the command to the `auvplan` Typer app; `main()` runs it alone
(`python -c "from auvplan.ros.cli import main; main()" --mission NAME`). Nothing here imports
rospy: the node module loads it when the command runs, so `auvplan --help` works without ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

import typer

COMMAND = "ros-adapter"
HELP = (
    "Run the mission adapter as a ROS 1 node.\n\n"
    "Publishes ~plan, ~next_primitive, ~status, ~path (nav_msgs/Path) and ~markers "
    "(visualization_msgs/MarkerArray); listens to ~pose, ~odom, ~perception and ~faults; "
    "serves ~replan (std_srvs/Trigger). Poses are in grid cells (_frame_id:=grid, the "
    "default) or in metres (_frame_id:=map for ENU, _frame_id:=map_ned for NED). ROS "
    "remappings and private parameters follow the options, e.g. _latency_budget_s:=2.0 "
    "_algorithm:=policy_iteration __name:=adapter. "
    "--mission sets ~mission unless the parameter server already has it.\n\n"
    "Exit code: 0 when the node is stopped (Ctrl-C included), 2 when ROS, the master or the "
    "mission is missing or wrong. The reference is docs/ros.md."
)


def ros_adapter(
    mission: str | None = None,
    ros_args: Sequence[str] = (),
    node_name: str | None = None,
) -> int:
    """Run the node (blocks until ROS shuts it down); returns the exit code."""
    try:
        from auvplan.ros.lifecycle import NODE_NAME, run_node
    except KeyboardInterrupt:  # Ctrl-C while the modules load: a clean stop, like later
        return 0
    return run_node(mission, list(ros_args), node_name or NODE_NAME)


def _command(
    ctx: typer.Context,
    mission: Annotated[
        str | None,
        typer.Option(
            "--mission",
            "-m",
            metavar="SCENARIO_OR_FILE",
            help="A bundled scenario's name or a mission file (sets ~mission if unset).",
        ),
    ] = None,
) -> None:
    raise typer.Exit(ros_adapter(mission, list(ctx.args)))


def register(app: typer.Typer) -> None:
    """Add `ros-adapter` to a Typer app (extra arguments go to ROS as remappings)."""
    app.command(
        COMMAND,
        help=HELP,
        context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    )(_command)


def main(argv: Sequence[str] | None = None) -> None:
    """Run `ros-adapter` as a program of its own."""
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    register(app)
    app(args=list(argv) if argv is not None else None, prog_name=f"auvplan {COMMAND}")
