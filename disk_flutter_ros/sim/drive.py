"""The spindle drive: how the achieved speed follows the commanded profile (lock-in).

A strong drive (``lock_in_amplitude_m`` None) follows the command exactly.

A weak drive models flutter lock-in phenomenologically: the energy the flutter takes
from the rotation (through the guides) exceeds what the drive can add, so once the
rim amplitude of an unstable mode exceeds ``lock_in_amplitude_m`` the achieved speed
stops rising with the command and stays where it is (in the zone) -- the flutter then
persists at its limit cycle. The drive can always slow down: when the command falls
below the held speed the speed follows it down (out of the zone, and the flutter
decays). It is released when the amplitude falls below ``release_fraction`` times the
threshold (hysteresis), and then catches up with the command. Only unstable modes
count, so the drive is also released as soon as the speed leaves the zone.

Per block the achieved speed changes by at most max(catch-up rate * dt, the command's own
change over the block), so it never jumps and follows a ramp exactly when tracking.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class DriveStep:
    """Result of one block: achieved speeds at its start and end, rpm, and any change of
    the lock state (``"engaged"``, ``"released"`` or None)."""

    start_rpm: float
    end_rpm: float
    change: str | None


class Drive:
    """Achieved-speed model (see the module docstring).

    Parameters
    ----------
    start_rpm : float
        Achieved speed at the start (the command's first value), rpm.
    lock_in_amplitude_m : float or None
        None: strong drive. Else the rim amplitude (m) above which the drive locks.
    release_fraction : float
        Release below this fraction of the threshold.
    catch_up_rpm_s : float
        Rate at which a released drive returns to the command, rpm/s.
    """

    def __init__(
        self,
        start_rpm: float,
        lock_in_amplitude_m: float | None,
        release_fraction: float,
        catch_up_rpm_s: float,
    ) -> None:
        self.speed_rpm = float(start_rpm)
        self.locked = False
        self._threshold = lock_in_amplitude_m
        self._release = release_fraction
        self._catch_up = catch_up_rpm_s

    def step(
        self, cmd_start_rpm: float, cmd_end_rpm: float, dt_s: float, flutter_amplitude_m: float
    ) -> DriveStep:
        """Advance one block of ``dt_s`` seconds.

        Parameters
        ----------
        cmd_start_rpm, cmd_end_rpm : float
            Commanded speed at the block's start and end, rpm.
        dt_s : float
            Block length, s.
        flutter_amplitude_m : float
            Largest rim amplitude of an unstable mode at the block start, m (0 if none).
        """
        s0 = self.speed_rpm
        change = None
        if self._threshold is not None:
            if not self.locked and flutter_amplitude_m > self._threshold:
                self.locked, change = True, "engaged"
            elif self.locked and flutter_amplitude_m < self._release * self._threshold:
                self.locked, change = False, "released"
        target = min(cmd_end_rpm, s0) if self.locked else cmd_end_rpm
        limit = max(self._catch_up * dt_s, abs(cmd_end_rpm - cmd_start_rpm)) + 1e-9
        if abs(target - s0) <= limit:
            s1 = target
        else:
            s1 = max(s0 + (limit if target > s0 else -limit), 0.0)
        self.speed_rpm = s1
        return DriveStep(s0, s1, change)
