//! No observer: `dhat = 0` always. With it Eq. (8) is the plain PD-plus-feedforward law
//! the paper compares against ("without SMDOB", Figures 2 and 4). Controller name `pd`.

use super::Observer;
use crate::{Joints, MAX_DOF};

#[derive(Debug, Clone, Default)]
pub struct NoObserver {
    zeros: Joints,
}

impl NoObserver {
    pub fn new() -> NoObserver {
        NoObserver {
            zeros: [0.0; MAX_DOF],
        }
    }
}

impl Observer for NoObserver {
    fn estimate(&self) -> &Joints {
        &self.zeros
    }
    fn velocity_estimate(&self) -> &Joints {
        &self.zeros
    }
    fn update(&mut self, _dq: &Joints, _nominal_acc: &Joints, _h: f64) {}
    fn reset(&mut self, _dq: &Joints) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::*;

    #[test]
    fn pd_estimate_is_always_zero() {
        let s = run_known_plant(Box::new(NoObserver::new()), sine_disturbance, 5.0);
        assert!(s.iter().all(|x| x.dhat == [0.0; MAX_DOF]));
        // The disturbance is really there: the estimate error is the whole disturbance.
        assert!(late_estimate_error(&s) > 0.9);
    }
}
