"""The controller-side URScript program coopkin uploads: a thread re-issues speedj (or servoj)
every control cycle with the joint targets read from RTDE input registers 24-29. A speedj or servoj
target is used only while it is fresh: when the command counter has not changed for
``STALE_CYCLES`` cycles the arm decelerates (stopj) until a new command arrives, so a PC that stalls
for a few milliseconds (a non-real-time OS) brings the arm to rest instead of leaving it at its last
speed, and goes on when it resumes; an RTDE watchdog ends the program when the PC stays silent
longer (default 10 Hz, the rate of ur_rtde's setWatchdog).

Registers (inputs): int 24 = command counter (the watchdog's heartbeat, echoed on output int 24 to
measure latency), int 25 = mode (0 idle, 1 speedj, 2 servoj, 3 stopj, 4 quit, 5 movej), double 24-29 =
joint speeds [rad/s] or positions [rad], double 30 = acceleration [rad/s^2], double 31 = servoj
lookahead [s] (movej: speed [rad/s]), double 32 = servoj gain. Output int 25 is set to 1 when a
movej has finished."""

from __future__ import annotations

#: Control cycles without a new command after which a speedj/servoj target counts as stale.
STALE_CYCLES = 3
MODE_IDLE, MODE_SPEEDJ, MODE_SERVOJ, MODE_STOP, MODE_QUIT, MODE_MOVEJ = 0, 1, 2, 3, 4, 5
INPUTS = ("input_int_register_24", "input_int_register_25",
          *(f"input_double_register_{i}" for i in range(24, 33)))


def control_program(period_s: float, speedj_time_s: float | None = None, watchdog_hz: float = 10.0) -> str:
    """Program text. ``speedj_time_s`` is speedj's t (default one control period, renewed every
    cycle); the document's configuration is t = 0.072 s. ``watchdog_hz``: the RTDE watchdog's minimum
    update rate of the command counter, below which the program ends."""
    t = period_s if speedj_time_s is None else speedj_time_s
    q = ", ".join(f"read_input_float_register({i})" for i in range(24, 30))
    return f"""def coopkin_control():
  rtde_set_watchdog("input_int_register_24", {watchdog_hz:g}, "stop")
  thread streamer():
    last = read_input_integer_register(24)
    stale = 0
    while True:
      mode = read_input_integer_register(25)
      target = [{q}]
      count = read_input_integer_register(24)
      if count == last:
        stale = stale + 1
      else:
        stale = 0
        last = count
      end
      if stale >= {STALE_CYCLES} and (mode == {MODE_SPEEDJ} or mode == {MODE_SERVOJ}):
        stopj(read_input_float_register(30))
      elif mode == {MODE_SPEEDJ}:
        speedj(target, read_input_float_register(30), {t:g})
      elif mode == {MODE_SERVOJ}:
        servoj(target, 0, 0, {period_s:g}, read_input_float_register(31), read_input_float_register(32))
      elif mode == {MODE_STOP}:
        stopj(read_input_float_register(30))
      elif mode == {MODE_MOVEJ}:
        movej(target, read_input_float_register(30), read_input_float_register(31))
        write_output_integer_register(25, 1)
      else:
        sync()
      end
    end
  end
  worker = run streamer()
  while read_input_integer_register(25) != {MODE_QUIT}:
    write_output_integer_register(24, read_input_integer_register(24))
    sync()
  end
  kill worker
  stopj(4.0)
end
"""
