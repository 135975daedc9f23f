# THz link-budget parameters used to compute each user's maximum service distance d_max(w).

# Carrier frequency [Hz], > 0
float64 carrier_frequency_hz
# Transmit power [W], > 0
float64 tx_power_w
# UAV antenna-array gain [dBi]
float64 uav_antenna_gain_dbi
# User antenna-array gain [dBi]
float64 user_antenna_gain_dbi
# Receiver noise bandwidth [Hz], > 0
float64 bandwidth_hz
# Receiver noise figure [dB], >= 0
float64 noise_figure_db
# Receiver noise temperature [K], > 0
float64 noise_temperature_k
# Molecular absorption at the carrier [dB/km], >= 0
float64 absorption_db_per_km
# Required BER as w -> 0 (lowest priority), in (0, 0.5)
float64 ber_lowest_priority
# Required BER at w = 1 (highest priority), in (0, ber_lowest_priority]
float64 ber_highest_priority
