"""The actor's lockstep bookkeeping (nodes.actor): the interaction in flight to each simulator, when its
command is resent, and when a simulator counts as stalled (dead?) among E. Interaction ids and
monotonic times only; the messages are held, never read here, so no rclpy import."""
from __future__ import annotations

import time

from intuphys_sim.plumbing import envs as environments

RESEND_DOUBLINGS = 4  # a command the simulator never takes is resent after 1, 2, 4, 8, then every 16 command_timeouts


class Pending:
    """The interaction the actor sent and waits to learn from."""

    def __init__(self, interaction_id, choice, pos, vel, command):
        self.id, self.choice, self.pos, self.vel, self.command = interaction_id, choice, pos, vel, command
        self.sent = self.resent = time.monotonic()
        self.resends = 0  # since the simulator last published the state of this interaction
        self.reward = None  # the IntrinsicReward message, once it is in
        self.given_up_at: float | None = None  # monotonic: its reward is lost (a restarted peer), go on then
        self.rejoin = False  # the run's next id to a simulator started again, which adopts it

    def resend_after(self, timeout: float) -> float:
        """Seconds after the last send that the next resend is due: `timeout`, doubled with each resend
        that went unanswered up to RESEND_DOUBLINGS times. A simulator that is gone for good (E > 1: the
        others go on) then costs the recording one command every 16 timeouts (32 s by default), not one
        every `timeout`."""
        return timeout * 2 ** min(self.resends, RESEND_DOUBLINGS)

    def resend_due(self, now: float, timeout: float) -> bool:
        return now - self.resent > self.resend_after(timeout)

    def mark_resent(self, now: float) -> None:
        self.resends += 1
        self.resent = now

    def alive_again(self) -> None:
        """The simulator published the state of this interaction again (restarted with its id_file, or
        after refusing commands): it is there, so the next resend waits `timeout` again."""
        self.resends = 0


class Env:
    """One environment as the actor sees it: the state its simulator waits on, the interaction
    sent to it and not yet learned from."""

    def __init__(self, k: int, num_envs: int):
        self.k = k
        self.label = environments.label(num_envs, k)  # 'env1: ' in log lines, '' with one environment
        self.state = None  # the latest SceneState message the simulator waits on
        self.next_states: dict[int, dict] = {}  # interaction id -> arrays of that state
        self.pending: Pending | None = None
        self.last_sent = -1  # interaction id of the last command sent: act once per state
        # The run's next id for this simulator: no command goes out below it, so a simulator started again
        # by hand (no id_file, counting from 0) is brought up to date instead of reusing the run's ids.
        self.floor = 0
        self.rejoined_at: float | None = None  # restarted: when; no command until the learners have its state
        # E > 1: its simulator looks dead (see stalled()): rounds go on without it.
        self.silent = False
        self.idle_since: float | None = None  # monotonic time its last interaction was learned or given up
        self.cmd_pub = None  # the node's force_command publisher of this environment

    def reset(self) -> None:
        self.pending, self.next_states, self.last_sent, self.silent, self.idle_since = None, {}, -1, False, None

    def restarted(self) -> None:
        """Its simulator started again and counts from an id below the run's (no id_file): what was in
        flight is gone; the next command carries the run's next id, which the new simulator adopts."""
        if self.state is not None:
            self.floor = max(self.floor, self.last_sent + 1, self.state.interaction_id)
        self.reset()
        self.rejoined_at = time.monotonic()

    def next_id(self) -> int:
        """The interaction id of the command for the state the simulator waits on."""
        return max(self.state.interaction_id, self.floor)

    def waits_on(self, p: Pending) -> bool:
        """The simulator still waits on the command of `p`: its state is that interaction's, or older (a
        new simulator that has not yet taken the run's id)."""
        return self.state is not None and self.state.interaction_id <= p.id

    def stalled(self, now: float, timeout: float) -> str | None:
        """What its simulator has not done for `timeout` s (it died?), or None: not taken the command
        in flight, or, with nothing in flight, not published the state after the last interaction. The
        latter is a simulator killed between its transition and its next state: in the stationary mode
        every push resets, so the actor learns from the reward alone and is left with no state to act on."""
        p = self.pending
        if self.silent or self.state is None:
            return None
        if p is not None:
            waited = now - p.sent
            return (f"has not taken interaction {p.id} for {waited:.1f} s"
                    if self.waits_on(p) and waited > timeout else None)
        if self.idle_since is None or self.state.interaction_id > self.last_sent:
            return None
        waited = now - self.idle_since
        return (f"has published no state after interaction {self.last_sent} for {waited:.1f} s"
                if waited > timeout else None)

    def waiting(self) -> bool:
        """The simulator waits on a state this actor has not acted on, and nothing is in flight."""
        return self.state is not None and self.pending is None and self.state.interaction_id > self.last_sent
