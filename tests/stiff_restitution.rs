//! The `stiff` variant (data/campaigns/sensitivity-stiff.toml): Y = 1e8 Pa for both materials,
//! with the normal damping scaled by 10^{-2/5} so that every head-on restitution stays what
//! it is at 1e7. Read from the campaign's own member scenes (so `set` with an array index is
//! checked too) and compared against an accurate integration of the contact law (RK4,
//! `common::reference_head_on`): a feed sphere on the floor and on the ball, at each run's
//! speed, before and after.

mod common;
use common::reference_head_on;
use dembreak::campaign::Manifest;
use dembreak::contact::{hertz, PairParams};
use dembreak::scene::Scene;
use std::path::Path;

/// What a feed sphere meets head-on.
#[derive(Clone, Copy, Debug)]
enum Body {
    /// The steel floor: a wall of infinite mass and radius.
    Floor,
    /// The steel ball.
    Ball,
    /// Another feed sphere.
    Twin,
}

/// Head-on restitution of a feed sphere meeting `body` at speed v.
fn restitution(scene: &Scene, body: Body, v: f64) -> f64 {
    let other = if matches!(body, Body::Twin) { "limestone" } else { "steel" };
    let lime = &scene.materials["limestone"];
    let steel = &scene.materials[other];
    let pair = scene.pair("limestone", other).expect("the pair");
    let p = PairParams::mix(
        [lime.youngs_modulus, steel.youngs_modulus],
        [lime.poisson_ratio, steel.poisson_ratio],
        0.0,
        0.0,
        pair.normal_damping,
    );
    let d = scene.bed.as_ref().unwrap().diameter;
    let m = lime.density * std::f64::consts::PI / 6.0 * d.powi(3);
    let (m_eff, r_eff) = match body {
        Body::Ball => {
            let bc = scene.ball.as_ref().unwrap();
            let mb = steel.density * std::f64::consts::PI / 6.0 * bc.diameter.powi(3);
            (m * mb / (m + mb), 0.5 * d * 0.5 * bc.diameter / (0.5 * d + 0.5 * bc.diameter))
        }
        Body::Floor => (m, 0.5 * d),
        Body::Twin => (0.5 * m, 0.25 * d),
    };
    let t_c = hertz::contact_time(m_eff, r_eff, p.e_star, v);
    reference_head_on(m_eff, p.e_star, r_eff, p.damping, v, 3.0 * t_c, 300_000).1 / v
}

#[test]
fn stiff_members_keep_the_restitution_of_the_default() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (manifest, _) = Manifest::from_file(&root.join("data/campaigns/sensitivity-stiff.toml")).unwrap();
    assert_eq!(manifest.members.len(), 16);
    for run in ["paper-run1", "paper-run2"] {
        let default = Scene::load(&root.join(format!("data/scenes/{run}.toml"))).unwrap();
        let member = manifest.members.iter().find(|m| m.name.starts_with(&format!("{run}-stiff-"))).unwrap();
        let stiff = Scene::from_toml(&member.scene_toml, Path::new(&member.name)).unwrap();
        for m in ["limestone", "steel"] {
            assert_eq!(stiff.materials[m].youngs_modulus, 1e8, "{run}: {m}");
        }
        let v = default.ball.as_ref().unwrap().impact_speed;
        // The floor and the ball (the two), and another feed sphere.
        for body in [Body::Floor, Body::Ball, Body::Twin] {
            let (e0, e1) = (restitution(&default, body, v), restitution(&stiff, body, v));
            eprintln!("{run}, {body:?} at {v} m/s: restitution {e0:.9} (1e7) and {e1:.9} (1e8)");
            assert!(e0 < 0.99, "the damping matters here ({e0})");
            assert!((e1 - e0).abs() < 1e-9, "{run}, {body:?}: {e1} against {e0}");
        }
        // With the default damping the stiffer spheres would bounce lower: the same damping
        // time against a contact 10^{2/5} = 2.5 times shorter.
        let mut unscaled = stiff.clone();
        unscaled.pairs = default.pairs.clone();
        let (e0, e2) = (restitution(&default, Body::Floor, v), restitution(&unscaled, Body::Floor, v));
        assert!(e0 - e2 > 1e-2, "the scaling matters: {e2} against {e0}");
    }
}
