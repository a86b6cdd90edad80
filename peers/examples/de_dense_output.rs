use differential_equations::control::ControlFlag;
use differential_equations::interpolate::Interpolation;
use differential_equations::methods::{DormandPrince, ExplicitRungeKutta, Ordinary};
use differential_equations::ode::{ODE, solve_ode};
use differential_equations::solout::Solout;
use differential_equations::solution::Solution;

struct Osc;
impl ODE<f64, [f64; 2]> for Osc {
    fn diff(&self, _t: f64, y: &[f64; 2], d: &mut [f64; 2]) { d[0] = y[1]; d[1] = -y[0]; }
}
struct Mid { worst_mid: f64, worst_end: f64 }
impl Solout<f64, [f64; 2]> for Mid {
    fn solout<I: Interpolation<f64, [f64; 2]> + ?Sized>(&mut self, t: f64, tp: f64, y: &[f64; 2], _yp: &[f64; 2], it: &mut I, _s: &mut Solution<f64, [f64; 2]>) -> ControlFlag<f64, [f64; 2]> {
        if t > tp {
            for f in [0.25, 0.5, 0.75] {
                let tm = tp + f * (t - tp);
                let ym = it.interpolate(tm).unwrap();
                self.worst_mid = self.worst_mid.max((ym[0] - tm.cos()).abs());
            }
            self.worst_end = self.worst_end.max((y[0] - t.cos()).abs());
        }
        ControlFlag::Continue
    }
}
fn main() {
    for rtol in [1e-6, 1e-9, 1e-12] {
        let mut m = ExplicitRungeKutta::<Ordinary, DormandPrince, f64, [f64; 2], 8, 12, 16>::dop853().rtol(rtol).atol(rtol);
        let mut so = Mid { worst_mid: 0.0, worst_end: 0.0 };
        let s = solve_ode(&mut m, &Osc, 0.0, 10.0, &[1.0, 0.0], &mut so).unwrap();
        println!("rtol {rtol:e}: steps {} error at step ends {:.2e}, inside steps {:.2e}", s.steps.accepted, so.worst_end, so.worst_mid);
    }
}
