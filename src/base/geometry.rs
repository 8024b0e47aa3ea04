//! Tank geometry and pose.
//!
//! The body (tank) frame has x along the length from the inner left wall, y up from the inner bottom and
//! z across the breadth. The world frame coincides with it at phi = 0. The tank rolls about the axis
//! through `center` parallel to z: r_world = c + R(phi) (r_body - c), v = phi' e_z x (r - c)
//! (docs/method.md "Walls").

use nalgebra::Vector3;

pub type Vec3 = Vector3<f64>;

/// The tank's pose at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Roll angle, rad, counter-clockwise positive.
    pub phi: f64,
    /// Roll rate, rad/s.
    pub phi_dot: f64,
    /// A point of the roll axis, m (body = world at phi = 0).
    pub center: Vec3,
    cos: f64,
    sin: f64,
}

impl Pose {
    pub fn new(phi: f64, phi_dot: f64, center: Vec3) -> Pose {
        Pose {
            phi,
            phi_dot,
            center,
            cos: phi.cos(),
            sin: phi.sin(),
        }
    }

    /// World position of a body-frame point.
    #[inline]
    pub fn to_world(&self, body: &Vec3) -> Vec3 {
        let d = body - self.center;
        Vec3::new(
            self.center.x + self.cos * d.x - self.sin * d.y,
            self.center.y + self.sin * d.x + self.cos * d.y,
            body.z,
        )
    }

    /// Body-frame coordinates of a world point.
    #[inline]
    pub fn to_body(&self, world: &Vec3) -> Vec3 {
        let d = world - self.center;
        Vec3::new(
            self.center.x + self.cos * d.x + self.sin * d.y,
            self.center.y - self.sin * d.x + self.cos * d.y,
            world.z,
        )
    }

    /// Velocity of the rigid tank at a world point: phi' e_z x (r - c).
    #[inline]
    pub fn rigid_velocity(&self, world: &Vec3) -> Vec3 {
        let d = world - self.center;
        Vec3::new(-self.phi_dot * d.y, self.phi_dot * d.x, 0.0)
    }

    /// Acceleration of the rigid tank at a world point, with roll acceleration `phi_ddot`:
    /// phi'' e_z x (r - c) - phi'^2 (r - c) in the roll plane.
    #[inline]
    pub fn rigid_acceleration(&self, world: &Vec3, phi_ddot: f64) -> Vec3 {
        let d = world - self.center;
        let w2 = self.phi_dot * self.phi_dot;
        Vec3::new(-phi_ddot * d.y - w2 * d.x, phi_ddot * d.x - w2 * d.y, 0.0)
    }

    /// A body-frame vector expressed in the world frame.
    #[inline]
    pub fn vector_to_world(&self, v: &Vec3) -> Vec3 {
        Vec3::new(
            self.cos * v.x - self.sin * v.y,
            self.sin * v.x + self.cos * v.y,
            v.z,
        )
    }

    /// A world-frame vector expressed in the body frame.
    #[inline]
    pub fn vector_to_body(&self, v: &Vec3) -> Vec3 {
        Vec3::new(
            self.cos * v.x + self.sin * v.y,
            -self.sin * v.x + self.cos * v.y,
            v.z,
        )
    }
}

/// Inner box of the tank in the body frame.
#[derive(Debug, Clone, Copy)]
pub struct TankBox {
    pub length: f64,
    pub height: f64,
    /// Breadth along z; only a geometric extent in 3D.
    pub breadth: f64,
    pub dim: usize,
    pub lid: bool,
}

impl TankBox {
    /// True when a body-frame point is outside the walls by more than `tolerance` (m). With an open
    /// top, points above the tank are still inside (splashes).
    /// Inward normal of the wall face a first-layer boundary particle belongs to: the particle is outside
    /// the inner box along exactly one axis, by less than one spacing. Corner and deeper particles: None.
    pub fn face_normal(&self, b: &Vec3, l0: f64) -> Option<Vec3> {
        let mut normal = None;
        let mut outside_axes = 0;
        let axes = if self.dim == 3 { 3 } else { 2 };
        let upper = [self.length, self.height, self.breadth];
        for a in 0..axes {
            let mut n = Vec3::zeros();
            let d = if b[a] < 0.0 {
                n[a] = 1.0;
                -b[a]
            } else if b[a] > upper[a] && (a != 1 || self.lid) {
                n[a] = -1.0;
                b[a] - upper[a]
            } else {
                continue;
            };
            outside_axes += 1;
            if d < l0 {
                normal = Some(n);
            }
        }
        if outside_axes == 1 {
            normal
        } else {
            None
        }
    }

    /// Mirrors a body-frame point that crossed a wall surface back inside, and reverses the normal
    /// component of its velocity relative to the wall with restitution `e` if it still moves outwards.
    /// Returns whether anything was changed.
    pub fn reflect_inside(&self, p: &mut Vec3, v_rel: &mut Vec3, e: f64) -> bool {
        let mut hit = false;
        let mut axis = |a: usize, hi: Option<f64>| {
            if p[a] < 0.0 {
                p[a] = -p[a];
                if v_rel[a] < 0.0 {
                    v_rel[a] *= -e;
                }
                hit = true;
            }
            if let Some(h) = hi {
                if p[a] > h {
                    p[a] = 2.0 * h - p[a];
                    if v_rel[a] > 0.0 {
                        v_rel[a] *= -e;
                    }
                    hit = true;
                }
            }
        };
        axis(0, Some(self.length));
        axis(1, self.lid.then_some(self.height));
        if self.dim == 3 {
            axis(2, Some(self.breadth));
        }
        hit
    }

    pub fn is_outside(&self, p: &Vec3, tolerance: f64) -> bool {
        let below = p.y < -tolerance;
        let sides = p.x < -tolerance || p.x > self.length + tolerance;
        let top = self.lid && p.y > self.height + tolerance;
        let depth = self.dim == 3 && (p.z < -tolerance || p.z > self.breadth + tolerance);
        below || sides || top || depth
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect_inside_mirrors_a_crossing_and_reverses_the_outward_velocity() {
        let tank = TankBox {
            length: 1.0,
            height: 0.5,
            breadth: 0.1,
            dim: 2,
            lid: false,
        };
        let (mut p, mut v) = (Vec3::new(-0.01, 0.2, 0.0), Vec3::new(-1.0, 0.3, 0.0));
        assert!(tank.reflect_inside(&mut p, &mut v, 0.2));
        assert!((p.x - 0.01).abs() < 1e-15 && (v.x - 0.2).abs() < 1e-15 && v.y == 0.3);
        // Above an open top is not a crossing; inside nothing changes.
        let (mut p, mut v) = (Vec3::new(0.5, 0.7, 0.0), Vec3::new(0.0, 1.0, 0.0));
        assert!(!tank.reflect_inside(&mut p, &mut v, 0.2));
        let (mut p, mut v) = (Vec3::new(1.02, 0.1, 0.0), Vec3::new(0.5, 0.0, 0.0));
        assert!(tank.reflect_inside(&mut p, &mut v, 0.2));
        assert!((p.x - 0.98).abs() < 1e-12 && (v.x + 0.1).abs() < 1e-15);
    }

    #[test]
    fn world_body_round_trip_and_rigid_velocity() {
        let pose = Pose::new(0.3, 0.7, Vec3::new(0.45, 0.47, 0.0));
        let b = Vec3::new(0.1, 0.02, 0.03);
        let w = pose.to_world(&b);
        assert!((pose.to_body(&w) - b).norm() < 1e-15);
        // Counter-clockwise: the right end of the tank rises.
        let right = pose.to_world(&Vec3::new(0.9, 0.47, 0.0));
        assert!(right.y > 0.47);
        let v = pose.rigid_velocity(&Vec3::new(0.45 + 1.0, 0.47, 0.0));
        assert!((v - Vec3::new(0.0, 0.7, 0.0)).norm() < 1e-15);
    }
}
