# Health of the LoRa link and the mecanum base, published by base_driver on /base/status.

uint8 PATH_NONE=0
uint8 PATH_SENDING=1              # chunks of a PATH still being delivered
uint8 PATH_FOLLOWING=2
uint8 PATH_DONE=3
uint8 PATH_BLOCKED=4              # the base could not continue (obstacle, stall)
uint8 PATH_CANCELLED=5
uint8 PATH_FAILED=6               # delivery failed after all retries

std_msgs/Header header
bool link_up                      # telemetry received within the command timeout
float64 last_rx_age_s             # time since the last authenticated frame [s]
float32 rssi_dbm                  # NaN when the module does not report it
float32 snr_db                    # NaN when the module does not report it
string region                     # EU868 | US915
string sub_band                   # e.g. "g1 (1%)" / "g3 (10%)"
float32 duty_cycle_limit          # allowed fraction of air time (0.01, 0.1, or 1 with dwell only)
float64 airtime_window_s          # window over which the budget is enforced [s]
float64 airtime_used_s            # transmitted in the current window [s]
float64 airtime_left_s            # still allowed in the current window [s]
uint32 frames_sent
uint32 frames_received
uint32 frames_lost                # gaps in the received sequence numbers, over all sessions
uint32 frames_rejected            # bad MAC, replayed counter, malformed
uint32 frames_retried
uint32 frames_deferred            # held back by the duty-cycle budget
float32 battery_voltage           # [V], NaN if unknown
float32 battery_pct               # [0..100], NaN if unknown
uint8 path_state
uint32 path_id
uint32 waypoint_index             # next waypoint the base is driving to
uint32 waypoint_count
uint16 base_flags                 # raw status bits from the base (see docs/lora_protocol.md)
