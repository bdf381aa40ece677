//! The external disturbance torque `d(t)` of Eqs. (44) and (47), one signal per joint.

use crate::{Joints, MAX_DOF};
use scenario::{Shape, Signal};

/// `d(t)`, evaluated without allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    dof: usize,
    signals: [Signal; MAX_DOF],
}

const ZERO: Signal = Signal {
    offset: 0.0,
    amplitude: 0.0,
    omega: 0.0,
    shape: Shape::Constant,
};

impl Disturbance {
    /// One signal per joint. A validated scenario has exactly `dof <= MAX_DOF` signals;
    /// any beyond `MAX_DOF` are ignored rather than panicking.
    pub fn new(signals: &[Signal]) -> Disturbance {
        let dof = signals.len().min(MAX_DOF);
        let mut all = [ZERO; MAX_DOF];
        all[..dof].copy_from_slice(&signals[..dof]);
        Disturbance { dof, signals: all }
    }

    /// No disturbance on `dof` joints.
    pub fn zero(dof: usize) -> Disturbance {
        Disturbance {
            dof: dof.min(MAX_DOF),
            signals: [ZERO; MAX_DOF],
        }
    }

    pub fn dof(&self) -> usize {
        self.dof
    }

    /// `d(t)`; entries beyond `dof` are 0.0.
    #[inline]
    pub fn at(&self, t: f64) -> Joints {
        let mut d = [0.0; MAX_DOF];
        for (dj, s) in d.iter_mut().zip(&self.signals[..self.dof]) {
            *dj = s.value(t);
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disturbance_matches_each_joints_signal_and_pads_with_zero() {
        let signals = [
            Signal {
                offset: 0.0,
                amplitude: 0.2,
                omega: 0.5,
                shape: Shape::Cos,
            },
            Signal {
                offset: 0.1,
                amplitude: 0.2,
                omega: 0.5,
                shape: Shape::Sin,
            },
        ];
        let d = Disturbance::new(&signals);
        for t in [0.0, 0.3, 1.7, 12.5] {
            let v = d.at(t);
            assert_eq!(v[0], 0.2 * (0.5 * t).cos());
            assert_eq!(v[1], 0.1 + 0.2 * (0.5 * t).sin());
            assert!(v[2..].iter().all(|&x| x == 0.0));
        }
    }
}
