//! Transducers: seeded Gaussian noise, then ADC quantisation and clipping at full scale.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check_non_negative, check_positive, check_range};
use crate::rng::NoiseRng;

/// One measured quantity's transducer and converter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelConfig {
    /// Standard deviation of the additive white Gaussian noise, in the channel's unit.
    pub noise_std: f64,
    /// ADC full scale: readings are clipped to ± this, in the channel's unit.
    pub full_scale: f64,
    /// ADC resolution in bits over ± full scale; 0 disables quantisation.
    pub adc_bits: u32,
}

impl ChannelConfig {
    const fn new(noise_std: f64, full_scale: f64, adc_bits: u32) -> Self {
        Self {
            noise_std,
            full_scale,
            adc_bits,
        }
    }

    fn validate(&self, field: &str) -> Result<(), ConfigError> {
        check_non_negative(&format!("{field}.noise_std"), self.noise_std)?;
        check_positive(&format!("{field}.full_scale"), self.full_scale)?;
        check_range(
            &format!("{field}.adc_bits"),
            f64::from(self.adc_bits),
            0.0,
            32.0,
        )?;
        Ok(())
    }

    /// LSB size, or 0 without quantisation.
    fn lsb(&self) -> f64 {
        if self.adc_bits == 0 {
            0.0
        } else {
            self.full_scale / f64::from(1u32 << (self.adc_bits - 1).min(31))
        }
    }
}

/// All transducers. Defaults: 16-bit converters, noise of a good lab transducer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Seed of the noise; the same seed gives the same noise, bit for bit.
    pub seed: u64,
    /// Table displacement (LVDT), m.
    pub displacement: ChannelConfig,
    /// Table velocity, m/s.
    pub velocity: ChannelConfig,
    /// Table acceleration (accelerometer), m/s².
    pub acceleration: ChannelConfig,
    /// Specimen acceleration, m/s².
    pub specimen_acceleration: ChannelConfig,
    /// Load pressure p_L, Pa.
    pub load_pressure: ChannelConfig,
    /// Spool position, A-equivalent.
    pub spool: ChannelConfig,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            displacement: ChannelConfig::new(1e-6, 0.1, 16),
            velocity: ChannelConfig::new(1e-4, 1.0, 16),
            acceleration: ChannelConfig::new(5e-3, 50.0, 16),
            specimen_acceleration: ChannelConfig::new(5e-3, 100.0, 16),
            load_pressure: ChannelConfig::new(1e3, 25e6, 16),
            spool: ChannelConfig::new(0.0, 0.12, 16),
        }
    }
}

impl SensorConfig {
    /// Checks every channel; errors name `prefix.channel.field`.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for (name, ch) in self.channels() {
            ch.validate(&format!("{prefix}.{name}"))?;
        }
        Ok(())
    }

    fn channels(&self) -> [(&'static str, &ChannelConfig); 6] {
        [
            ("displacement", &self.displacement),
            ("velocity", &self.velocity),
            ("acceleration", &self.acceleration),
            ("specimen_acceleration", &self.specimen_acceleration),
            ("load_pressure", &self.load_pressure),
            ("spool", &self.spool),
        ]
    }
}

/// One sample of every transducer, at one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurements {
    /// Table displacement x_p, m.
    pub displacement_m: f64,
    /// Table velocity ẋ_p, m/s.
    pub velocity_m_s: f64,
    /// Table acceleration ẍ_p, m/s².
    pub acceleration_m_s2: f64,
    /// Specimen acceleration ẍ_s, m/s² (0 for transfer-function models).
    pub specimen_acceleration_m_s2: f64,
    /// Load pressure p_L, Pa (0 for transfer-function models).
    pub load_pressure_pa: f64,
    /// Spool position x_v, A-equivalent (0 for transfer-function models).
    pub spool_a: f64,
}

/// The transducer chain in use: configuration plus the noise generator's state.
#[derive(Debug, Clone)]
pub struct Sensors {
    cfg: SensorConfig,
    lsb: [f64; 6],
    rng: NoiseRng,
}

impl Sensors {
    /// A chain from a validated config.
    pub fn new(cfg: &SensorConfig) -> Result<Self, ConfigError> {
        cfg.validate("plant.sensors")?;
        let ch = cfg.channels();
        Ok(Self {
            lsb: core::array::from_fn(|i| ch[i].1.lsb()),
            rng: NoiseRng::new(cfg.seed),
            cfg: cfg.clone(),
        })
    }

    /// Adds noise, clips and quantises the first `channels` fields of the exact `m` (in the
    /// order of [`Measurements`]); the others are not measured and read 0.
    pub fn measure(&mut self, m: &Measurements, channels: usize) -> Measurements {
        let exact = [
            m.displacement_m,
            m.velocity_m_s,
            m.acceleration_m_s2,
            m.specimen_acceleration_m_s2,
            m.load_pressure_pa,
            m.spool_a,
        ];
        let ch = self.cfg.channels();
        let mut out = [0.0; 6];
        for i in 0..channels.min(6) {
            let c = ch[i].1;
            let mut v = exact[i];
            if c.noise_std > 0.0 {
                v += c.noise_std * self.rng.gaussian();
            }
            v = v.clamp(-c.full_scale, c.full_scale);
            if self.lsb[i] > 0.0 {
                v = (v / self.lsb[i]).round() * self.lsb[i];
            }
            out[i] = v;
        }
        Measurements {
            displacement_m: out[0],
            velocity_m_s: out[1],
            acceleration_m_s2: out[2],
            specimen_acceleration_m_s2: out[3],
            load_pressure_pa: out[4],
            spool_a: out[5],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact() -> Measurements {
        Measurements {
            displacement_m: 0.0123456,
            velocity_m_s: -0.2,
            acceleration_m_s2: 3.3,
            specimen_acceleration_m_s2: 500.0,
            load_pressure_pa: 1e6,
            spool_a: 0.05,
        }
    }

    #[test]
    fn same_seed_same_noise_and_values_on_the_adc_grid() {
        let cfg = SensorConfig::default();
        let (mut a, mut b) = (Sensors::new(&cfg).unwrap(), Sensors::new(&cfg).unwrap());
        for _ in 0..100 {
            assert_eq!(a.measure(&exact(), 6), b.measure(&exact(), 6));
        }
        let m = a.measure(&exact(), 6);
        let lsb = 0.1 / 32768.0;
        let steps = m.displacement_m / lsb;
        assert!((steps - steps.round()).abs() < 1e-9);
        // Clipped at full scale (100 m/s²).
        assert_eq!(m.specimen_acceleration_m_s2, 100.0);
        let mut c = Sensors::new(&SensorConfig { seed: 2, ..cfg }).unwrap();
        let differs = (0..10).any(|_| c.measure(&exact(), 6) != a.measure(&exact(), 6));
        assert!(differs);
    }

    #[test]
    fn noise_has_the_configured_std() {
        let cfg = SensorConfig {
            acceleration: ChannelConfig::new(0.1, 50.0, 0),
            ..SensorConfig::default()
        };
        let mut s = Sensors::new(&cfg).unwrap();
        let n = 50_000;
        let var: f64 = (0..n)
            .map(|_| (s.measure(&exact(), 6).acceleration_m_s2 - 3.3).powi(2))
            .sum::<f64>()
            / n as f64;
        assert!((var.sqrt() - 0.1).abs() < 0.002, "std {}", var.sqrt());
    }

    #[test]
    fn bad_channel_is_named() {
        let mut cfg = SensorConfig::default();
        cfg.load_pressure.full_scale = -1.0;
        let e = Sensors::new(&cfg).unwrap_err().to_string();
        assert!(e.contains("plant.sensors.load_pressure.full_scale"), "{e}");
    }
}
