//! The scenario file (MODEL.md §9): what is simulated, in SI units.
//!
//! Parsing is strict: every section but `initial` has the defaults of the
//! contract, an unknown or repeated field is an error, a section must be an
//! object (not an array read by position), and [`Scenario::validate`]
//! checks every value, naming the field and the value in its error.

mod error;
mod json;
mod load;
mod overrides;
pub mod text;
mod validate;

pub use error::ScenarioError;
pub use json::{MAX_NESTING, parse as parse_json};
pub use load::{EMBEDDED_ORIGIN, MAX_FILE_BYTES, load, load_text, read_file};
pub use overrides::{MAX_PATH_KEYS, apply_override, apply_set};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The Table 1 scenario of the paper, embedded as the default run.
pub const TABLE1_JSON: &str = include_str!("../../fixtures/table1.json");

/// Which model of the device is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// Rigid PZT, state (x2, v2) (Eq. 10-11).
    Rigid,
    /// Compliant PZT, state (x1, v1, x2, v2) (Eq. 8).
    Compliant,
}

/// A whole scenario. Field names follow MODEL.md §9.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The model; the only field without a default.
    pub model: ModelKind,
    /// Inertial mass and slider.
    #[serde(default)]
    pub masses: Masses,
    /// The PZT stack and its RC charging circuit.
    #[serde(default)]
    pub piezo: Piezo,
    /// Friction between slider and guide.
    #[serde(default)]
    pub friction: FrictionParams,
    /// Gravity, incline and external load.
    #[serde(default)]
    pub environment: Environment,
    /// Optional springs and dampers to ground.
    #[serde(default)]
    pub supports: Supports,
    /// The waveform generator.
    #[serde(default)]
    pub drive: DriveParams,
    /// The state at t = 0; absent means at rest (in static equilibrium).
    #[serde(default)]
    pub initial: Option<Initial>,
    /// Engine and tolerances.
    #[serde(default)]
    pub solver: SolverParams,
}

/// Masses in kg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Masses {
    /// Inertial mass `m1`.
    pub m1: f64,
    /// Slider `m2`.
    pub m2: f64,
}

impl Default for Masses {
    fn default() -> Self {
        Self {
            m1: 3.14e-3,
            m2: 4.18e-3,
        }
    }
}

/// How the stack's damper acts (compliant model only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DampingForm {
    /// Eq. 8: the damper resists all relative motion, `-cp*(v2 - v1)`.
    #[default]
    Relative,
    /// Kelvin-Voigt: the damper acts on the elastic strain only.
    Elastic,
}

/// The PZT stack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Piezo {
    /// Piezoelectric coefficient in m/V.
    pub d33: f64,
    /// Number of layers `n`.
    pub layers: u32,
    /// Stack capacitance `C` in F.
    pub capacitance: f64,
    /// Series resistance `R` in ohm.
    pub resistance: f64,
    /// Stack stiffness `kp` in N/m (compliant model).
    pub stiffness: f64,
    /// Stack damping `cp` in N s/m (compliant model).
    pub damping: f64,
    /// Damper form (compliant model).
    pub damping_form: DampingForm,
}

impl Piezo {
    /// The RC time constant `tau = R C`, s.
    pub fn tau(&self) -> f64 {
        self.resistance * self.capacitance
    }

    /// Free elongation per volt, `n * d33`, in m/V (Eq. 3-4).
    pub fn gain(&self) -> f64 {
        f64::from(self.layers) * self.d33
    }
}

impl Default for Piezo {
    fn default() -> Self {
        Self {
            d33: 720e-12,
            layers: 50,
            capacitance: 0.18e-6,
            resistance: 60.0,
            stiffness: 2.083e8,
            damping: 61.1,
            damping_form: DampingForm::Relative,
        }
    }
}

/// Friction coefficients and the preload spring.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionParams {
    /// Static coefficient (forward, and backward unless overridden).
    pub mu_static: f64,
    /// Kinetic coefficient (forward, and backward unless overridden).
    pub mu_kinetic: f64,
    /// Static coefficient for backward motion; `null` means `mu_static`.
    pub mu_static_backward: Option<f64>,
    /// Kinetic coefficient for backward motion; `null` means `mu_kinetic`.
    pub mu_kinetic_backward: Option<f64>,
    /// Preload spring stiffness in N/m.
    pub spring_stiffness: f64,
    /// Preload spring compression in m.
    pub spring_compression: f64,
}

impl Default for FrictionParams {
    fn default() -> Self {
        Self {
            mu_static: 0.3,
            mu_kinetic: 0.3,
            mu_static_backward: None,
            mu_kinetic_backward: None,
            spring_stiffness: 380.0,
            spring_compression: 0.0,
        }
    }
}

/// Gravity, incline and external load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Environment {
    /// Gravitational acceleration in m/s^2.
    pub g: f64,
    /// Incline of the guide in radians, within [-pi/2, pi/2].
    pub incline: f64,
    /// External load in N, pushing the slider towards `-`.
    pub load: f64,
}

impl Default for Environment {
    fn default() -> Self {
        Self {
            g: 9.81,
            incline: 0.0,
            load: 0.0,
        }
    }
}

/// Springs and dampers to ground (`k1`, `c1` on m1; `k3`, `c3` on m2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Supports {
    /// Spring from m1 to ground, N/m.
    pub k1: f64,
    /// Damper from m1 to ground, N s/m.
    pub c1: f64,
    /// Spring from m2 to ground, N/m.
    pub k3: f64,
    /// Damper from m2 to ground, N s/m.
    pub c3: f64,
}

/// Waveform shapes of the generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Shape {
    /// Fast edge, slow ramp (Fig. 1(a)).
    Sawtooth,
    /// A jump from 0 to `amplitude` at t = 0 (Eq. 2-4).
    Step,
    /// Piecewise linear over one period, from `points`.
    Pwl,
}

/// Direction of a sawtooth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveDirection {
    /// Fast rise, slow fall: the slider walks towards `+`.
    Forward,
    /// The time mirror: slow rise, fast fall.
    Backward,
}

/// The waveform generator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveParams {
    /// Waveform shape.
    pub shape: Shape,
    /// Sawtooth direction.
    pub direction: DriveDirection,
    /// Amplitude `U` in V.
    pub amplitude: f64,
    /// Frequency `f` in Hz; the period is `T = 1/f`.
    pub frequency: f64,
    /// The fast edge's share of the period, in [0, 1].
    pub rise_fraction: f64,
    /// Number of periods simulated.
    pub cycles: u64,
    /// `[phase, value]` pairs for `pwl`; value is a fraction of `amplitude`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<[f64; 2]>>,
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            shape: Shape::Sawtooth,
            direction: DriveDirection::Forward,
            amplitude: 150.0,
            frequency: 1000.0,
            rise_fraction: 0.0,
            cycles: 10,
            points: None,
        }
    }
}

/// The state at t = 0 (just before the drive starts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Initial {
    /// Inertial mass position, m (compliant only; rigid derives it).
    pub x1: f64,
    /// Inertial mass velocity, m/s (compliant only; rigid derives it).
    pub v1: f64,
    /// Slider position, m.
    pub x2: f64,
    /// Slider velocity, m/s.
    pub v2: f64,
}

/// Which engine runs the hybrid system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EngineKind {
    /// Embedded adaptive Runge-Kutta with dense output and event location.
    Adaptive,
    /// Closed-form propagation of every (mode, piece) with proven root
    /// isolation; `rtol`, `atol` and `method` do not apply.
    Exact,
}

/// Adaptive integration methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Method {
    /// The faster method for the model, from the benches: DOPRI5 for the
    /// rigid model (its steps are set by the RC transient, where the cheaper
    /// step wins), DOP853 for the compliant model (about 3x fewer
    /// evaluations on the stack's ringing at rtol 1e-10).
    #[default]
    Auto,
    /// Dormand-Prince 5(4) with its 4th-order dense output.
    Dopri5,
    /// Tsitouras 5(4) with its 4th-order dense output.
    Tsit5,
    /// Verner's 7(6) pair with its 7th-order interpolant.
    Vern7,
    /// Hairer's DOP853: 8th order, error estimates of orders 5 and 3,
    /// 7th-order dense output.
    Dop853,
}

impl Method {
    /// The method `Auto` stands for with `model`; others stand for themselves.
    pub fn resolve(self, model: ModelKind) -> Method {
        match (self, model) {
            (Method::Auto, ModelKind::Rigid) => Method::Dopri5,
            (Method::Auto, ModelKind::Compliant) => Method::Dop853,
            (m, _) => m,
        }
    }
}

/// Engine and tolerances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverParams {
    /// Engine.
    pub engine: EngineKind,
    /// Integration method of the adaptive engine.
    pub method: Method,
    /// Relative tolerance of the local error.
    pub rtol: f64,
    /// Absolute tolerance, in SI units of position and velocity.
    pub atol: f64,
    /// Cap on integrator steps (accepted and rejected) for the whole run.
    pub max_steps: u64,
    /// Whether an integrator may step a linear mode by precomputed step
    /// maps (DOP853 does; `model::LinearForm`). `false` evaluates
    /// every stage, as for a non-linear model: the method's own cost, for
    /// benchmarking integrators against each other.
    pub step_maps: bool,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            engine: EngineKind::Adaptive,
            method: Method::Auto,
            rtol: 1e-10,
            atol: 1e-16,
            max_steps: 100_000_000,
            step_maps: true,
        }
    }
}

impl Scenario {
    /// The embedded Table 1 scenario.
    pub fn table1() -> Self {
        Self::from_json_str(TABLE1_JSON).expect("the embedded Table 1 scenario is valid")
    }

    /// Parses and validates a scenario from JSON text (strictly: see [`parse_json`]).
    pub fn from_json_str(text: &str) -> Result<Self, ScenarioError> {
        Self::from_value(json::parse(text)?)
    }

    /// Builds and validates a scenario from a JSON value (after overrides).
    pub fn from_value(value: serde_json::Value) -> Result<Self, ScenarioError> {
        check_shape(&value, template(), &mut String::new())?;
        let scenario: Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            ScenarioError::Field {
                field: field_name(&path),
                message: explain(&e.inner().to_string()),
            }
        })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// The drive period `T = 1/f` in s.
    pub fn period(&self) -> f64 {
        1.0 / self.drive.frequency
    }

    /// The RC time constant `tau = R*C` in s.
    pub fn tau(&self) -> f64 {
        self.piezo.tau()
    }

    /// Free elongation per volt, `n * d33`, in m/V (Eq. 3-4).
    pub fn gain(&self) -> f64 {
        self.piezo.gain()
    }
}

/// A field path for messages: clipped, and the root called by its name.
fn field_name(path: &str) -> String {
    if path.is_empty() || path == "." {
        "the top level".to_string()
    } else {
        text::clip_to(path, text::NAME_CHARS)
    }
}

/// The deserializer's message, clipped, with a reason where a number is
/// refused for an integer field.
fn explain(message: &str) -> String {
    let float = message
        .strip_prefix("invalid type: floating point `")
        .and_then(|rest| rest.split_once("`, expected "));
    match float {
        Some((x, ty @ ("u64" | "u32"))) => {
            let whole = x.parse::<f64>().is_ok_and(|v| v.fract() == 0.0);
            let why = if whole {
                "is beyond the range of this integer field"
            } else {
                "is not a whole number, and this field counts"
            };
            text::clean(&format!("{x} {why} (an integer {ty})"))
        }
        _ => text::clean(message),
    }
}

/// Every section and option filled in: the shapes a scenario may have.
fn template() -> &'static serde_json::Value {
    static TEMPLATE: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    TEMPLATE.get_or_init(|| {
        // Not `table1()`, which checks its shape against this template.
        let mut s: Scenario = serde_json::from_str(TABLE1_JSON).expect("Table 1 parses");
        s.initial = Some(Initial::default());
        s.friction.mu_static_backward = Some(0.0);
        s.friction.mu_kinetic_backward = Some(0.0);
        s.drive.points = Some(vec![[0.0, 0.0], [1.0, 1.0]]);
        serde_json::to_value(s).expect("a scenario serialises")
    })
}

/// Refuses an array where a section (an object) belongs, and anything but
/// a string where a name belongs: serde would read a struct from an array
/// by position and an enum from a one-key object. The rest is typed by serde.
fn check_shape(
    input: &serde_json::Value,
    template: &serde_json::Value,
    path: &mut String,
) -> Result<(), ScenarioError> {
    use serde_json::Value;
    let found = |v: &Value| match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    };
    let wrong = |path: &str, expected: &str| ScenarioError::Field {
        field: field_name(path),
        message: format!("expected {expected}, found {}", found(input)),
    };
    match (template, input) {
        (_, Value::Null) => Ok(()),
        (Value::Object(fields), Value::Object(given)) => {
            for (key, value) in given {
                let Some(inner) = fields.get(key) else {
                    continue;
                };
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
                check_shape(value, inner, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        (Value::Object(_), _) => Err(wrong(
            path,
            "an object of named fields (a section is read by name, not by position)",
        )),
        (Value::String(_), Value::String(_)) => Ok(()),
        (Value::String(name), _) => Err(wrong(
            path,
            &format!("a name in quotes, such as \"{name}\""),
        )),
        _ => Ok(()),
    }
}
