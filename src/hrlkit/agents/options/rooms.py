"""The eight hallway options of the rooms example (Sutton, Precup & Singh 1999, §3, Fig. 3)."""

from __future__ import annotations

from hrlkit.agents.options.models import subgoal_option
from hrlkit.agents.options.option import Option
from hrlkit.envs.four_rooms import HALLWAYS, ROOMS, FourRoomsEnv, room_states, state_of


def hallway_options(env: FourRoomsEnv | None = None, gamma: float = 0.9) -> list[Option]:
    """Two options per room, one to each of its hallways, in the order of ``ROOMS``.

    As in the paper, an option may start anywhere in its room and in the room's other hallway
    (the non-target hallway leading into it); it stops (β = 1) on reaching its target hallway
    and wherever it leaves that domain (a slip into the neighbouring room). Its policy is the
    best way to the target under the world's slips (value iteration of the subgoal MDP, see
    :func:`~hrlkit.agents.options.models.subgoal_option`); it does not depend on the goal.
    """
    model = (env or FourRoomsEnv()).model()
    options = []
    for room, (_, (first, second)) in ROOMS.items():
        for target, other in ((first, second), (second, first)):
            domain = room_states(room)
            domain[state_of(*HALLWAYS[other])] = True
            domain[state_of(*HALLWAYS[target])] = True
            options.append(
                subgoal_option(
                    model, domain, state_of(*HALLWAYS[target]), gamma, f"{room}->{target}"
                )
            )
    return options
