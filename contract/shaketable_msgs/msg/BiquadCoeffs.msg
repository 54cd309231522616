float64 alpha2
float64 alpha1
float64 alpha0
float64 beta1
float64 beta0
