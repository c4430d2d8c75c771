//! The seed report's wall treatment (§4, its `reflect()`): fixed boundary particles take part in
//! the density and momentum sums with their prescribed velocity, and a fluid particle that
//! crosses a wall plane is put back by mirroring its position and its normal velocity is
//! reversed and scaled by a restitution coefficient e (e = 1 elastic, e < 1 damped).

/// An axis-aligned box the fluid must stay inside, m (in D = 2 or 3 dimensions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb<const D: usize = 2> {
    pub min: [f64; D],
    pub max: [f64; D],
}

impl Aabb<2> {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.contains_point(&[x, y])
    }
}

impl<const D: usize> Aabb<D> {
    /// Whether `p` lies inside or on the box.
    pub fn contains_point(&self, p: &[f64; D]) -> bool {
        (0..D).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

/// Reflects a particle at `pos` with velocity `vel` back into `walls`; returns whether it had
/// crossed. Mirroring is done once per axis; a particle beyond twice the box stays clamped.
#[inline]
pub fn reflect<const D: usize>(
    walls: &Aabb<D>,
    restitution: f64,
    pos: &mut [f64; D],
    vel: &mut [f64; D],
) -> bool {
    let mut crossed = false;
    for axis in 0..D {
        let (lo, hi) = (walls.min[axis], walls.max[axis]);
        if pos[axis] < lo {
            pos[axis] = (2.0 * lo - pos[axis]).min(hi);
            if vel[axis] < 0.0 {
                vel[axis] *= -restitution;
            }
            crossed = true;
        } else if pos[axis] > hi {
            pos[axis] = (2.0 * hi - pos[axis]).max(lo);
            if vel[axis] > 0.0 {
                vel[axis] *= -restitution;
            }
            crossed = true;
        }
    }
    crossed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elastic_reflection_mirrors_position_and_reverses_normal_velocity() {
        let b = Aabb {
            min: [0.0, 0.0],
            max: [1.0, 1.0],
        };
        let (mut p, mut v) = ([-0.1, 0.5], [-2.0, 0.3]);
        assert!(reflect(&b, 1.0, &mut p, &mut v));
        assert!((p[0] - 0.1).abs() < 1e-15 && p[1] == 0.5);
        assert_eq!(v, [2.0, 0.3]);
        let (mut p, mut v) = ([0.5, 1.2], [0.0, 1.0]);
        assert!(reflect(&b, 0.5, &mut p, &mut v));
        assert!((p[1] - 0.8).abs() < 1e-12 && v[1] == -0.5);
        let (mut p, mut v) = ([0.5, 0.5], [1.0, 1.0]);
        assert!(!reflect(&b, 1.0, &mut p, &mut v));
    }
}
