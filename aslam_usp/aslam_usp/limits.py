"""What the LD-OEM 1000 accepts: motor speed, angle step, sectors, pulse rates, ID, range.

Protocol notes (reference/ld_oem_1000_protocol.md) §3.5 and §5: motor 5-20 Hz; angle step in
1/16 deg ticks, a multiple of 0.125 deg up to 1.0 deg that divides 5760 ticks; at most 8
sectors of which 4 measure; peak pulse rate 360 deg x f / step <= 14.4 kHz and mean pulse rate
(f x measured points) <= 10.8 kHz (TRANS_MEASURE result codes 1 and 2). The driver checks a
configuration against these before it talks to the device; the emulator refuses with them.
"""

MIN_MOTOR_HZ = 5
MAX_MOTOR_HZ = 20
MIN_SENSOR_ID = 1
MAX_SENSOR_ID = 254
MAX_PULSE_HZ = 14400.0
MAX_MEAN_PULSE_HZ = 10800.0
MAX_SECTORS = 8
MAX_MEASURING_SECTORS = 4
STEP_QUANTUM_TICKS = 2  # 0.125 deg
MAX_STEP_TICKS = 16  # 1.0 deg
RANGE_UNIT_M = 1.0 / 256.0
RANGE_CEILING_M = 65535 * RANGE_UNIT_M  # the largest DISTANCE word
