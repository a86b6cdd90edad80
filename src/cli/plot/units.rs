//! The units a figure shows a quantity in: one table for every path a study
//! varies and every figure it plots. The CSV holds SI units; a figure shows
//! `value * scale` in `unit`.

/// How one quantity is shown.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Shown {
    /// What it is, for the axis label and legend.
    pub name: String,
    /// Its unit on the figure ("" for a pure number).
    pub unit: &'static str,
    /// Figure value per SI value.
    pub scale: f64,
}

impl Shown {
    fn new(name: &str, unit: &'static str, scale: f64) -> Self {
        Self {
            name: name.to_string(),
            unit,
            scale,
        }
    }

    /// `name (unit)`, or the name alone for a pure number.
    pub(crate) fn label(&self) -> String {
        if self.unit.is_empty() {
            self.name.clone()
        } else {
            format!("{} ({})", self.name, self.unit)
        }
    }
}

/// How the varied `path` is shown; `max_abs` (SI) picks Hz or kHz.
pub(crate) fn of_path(path: &str, max_abs: f64) -> Shown {
    match path {
        "masses.m1" => Shown::new("inertial mass m1", "g", 1e3),
        "masses.m2" => Shown::new("slider mass m2", "g", 1e3),
        "drive.frequency" if max_abs >= 1e4 => Shown::new("drive frequency", "kHz", 1e-3),
        "drive.frequency" => Shown::new("drive frequency", "Hz", 1.0),
        "drive.amplitude" => Shown::new("drive amplitude U", "V", 1.0),
        "drive.rise_fraction" => Shown::new("rise fraction", "", 1.0),
        "drive.cycles" => Shown::new("cycles", "", 1.0),
        "friction.spring_compression" => Shown::new("spring compression", "mm", 1e3),
        "friction.spring_stiffness" => Shown::new("spring stiffness", "N/mm", 1e-3),
        "environment.load" => Shown::new("load", "N", 1.0),
        "environment.incline" => Shown::new("incline", "rad", 1.0),
        "environment.g" => Shown::new("g", "m/s²", 1.0),
        "piezo.capacitance" => Shown::new("capacitance C", "µF", 1e6),
        "piezo.resistance" => Shown::new("resistance R", "Ω", 1.0),
        "piezo.stiffness" => Shown::new("stack stiffness kp", "N/µm", 1e-6),
        "piezo.damping" => Shown::new("stack damping cp", "N s/m", 1.0),
        "piezo.d33" => Shown::new("d33", "pm/V", 1e12),
        p if p.starts_with("friction.mu_") => {
            Shown::new(p.trim_start_matches("friction."), "", 1.0)
        }
        // Any other path: its name, in the SI unit the CSV holds.
        p => Shown::new(p, "SI", 1.0),
    }
}

/// Which figure of a study's row a curve plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Figure {
    /// The last cycle's step over the period.
    #[value(name = "steady_velocity", alias = "steady-velocity")]
    SteadyVelocity,
    /// The whole run's displacement over its duration.
    #[value(name = "mean_velocity", alias = "mean-velocity")]
    MeanVelocity,
    /// The last cycle's step.
    #[value(name = "steady_step", alias = "steady-step")]
    SteadyStep,
}

impl Figure {
    /// How the figure is shown.
    pub(crate) fn shown(self) -> Shown {
        match self {
            Figure::SteadyVelocity => Shown::new("steady velocity", "mm/s", 1e3),
            Figure::MeanVelocity => Shown::new("mean velocity", "mm/s", 1e3),
            Figure::SteadyStep => Shown::new("steady step", "µm", 1e6),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frequency_reads_in_khz_from_ten_khz_on() {
        assert_eq!(of_path("drive.frequency", 2e4).unit, "kHz");
        assert_eq!(of_path("drive.frequency", 5e3).unit, "Hz");
        assert_eq!(of_path("masses.m1", 0.0).label(), "inertial mass m1 (g)");
    }
}
