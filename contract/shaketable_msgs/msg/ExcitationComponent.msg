float64 f_hz
float64 amplitude
float64 phase_rad
