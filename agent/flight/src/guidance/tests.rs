use super::*;
use crate::policy::nncs::SUN_CONE_MARGIN_DEG;

#[test]
fn dodecahedron_has_20_vertices_with_three_neighbours_each() {
    let v = dodecahedron(50.0);
    assert_eq!(v.len(), 20);
    assert!(v.iter().all(|p| (p.norm() - 50.0).abs() < 1e-9));
    // Edge angle of the dodecahedron: 41.81°.
    let edge = 41.81f64.to_radians();
    for a in &v {
        let k = v
            .iter()
            .filter(|b| (a.angle(b) - edge).abs() < 1e-3)
            .count();
        assert_eq!(k, 3);
    }
}

fn claim(from: u32, viewpoint: u16, arrival_t_s: f64) -> halo_proto::fleet::FleetMessage {
    announce(from, viewpoint, Vector3::zeros(), arrival_t_s)
}

fn announce(
    from: u32,
    viewpoint: u16,
    r_target_hill_m: Vector3<f64>,
    arrival_t_s: f64,
) -> halo_proto::fleet::FleetMessage {
    halo_proto::fleet::FleetMessage {
        from: DeputyId(from),
        tick: 0,
        intent: Some(halo_proto::fleet::Intent {
            viewpoint,
            r_target_hill_m: r_target_hill_m.into(),
            arrival_t_s,
        }),
        seen_points: vec![],
        rta: None,
    }
}

#[test]
fn a_transfer_crossing_a_neighbours_announced_one_is_refused_and_the_higher_id_replans() {
    let sc = Scenario::default();
    let mut g = Guidance::baseline(&sc);
    let hop_s = g.hop_time_s;
    let start = g.viewpoints[18];
    let alone = crate::observation::test_observation(10, start, Vector3::zeros());
    let nobody = Knowledge::new(DeputyId(2), sc.inspection.points, 0);
    let c = g.candidates(&alone, &nobody, DeputyId(2), &[hop_s], SunCheck::Off)[0].clone();
    let v_req = transfer_velocity(g.n, &start, &c.r_hill_m, hop_s).expect("a transfer");
    // A neighbour 30 m off, at rest, that announced a transfer to 3 m
    // beside this deputy's viewpoint, arriving at the same time.
    let mut obs = alone.clone();
    let side = start.cross(&c.r_hill_m).normalize();
    obs.neighbors = vec![Neighbor {
        id: DeputyId(1),
        r_hill_m: start + 30.0 * side,
        v_hill_mps: Vector3::zeros(),
    }];
    let beside = c.r_hill_m + 3.0 * side;
    let heard = |me: u32, from: u32| {
        let mut k = Knowledge::new(DeputyId(me), sc.inspection.points, 0);
        assert!(k.receive(announce(from, 7, beside, obs.t_s + hop_s)));
        k.advance(obs.tick);
        k
    };
    // Its coasting path is clear of the transfer (all that plant
    // sensors tell); its announced transfer is not.
    assert!(g.clear_of_neighbors(&obs, &g.neighbor_paths(&obs, &nobody), &v_req, hop_s));
    let paths = g.neighbor_paths(&obs, &heard(2, 1));
    assert!(!g.clear_of_neighbors(&obs, &paths, &v_req, hop_s));
    // Already flying that transfer: the higher id re-plans, the lower
    // keeps its path.
    g.target = Some(Target {
        viewpoint: Some(c.viewpoint),
        r_hill_m: c.r_hill_m,
        arrival_t_s: obs.t_s + hop_s,
    });
    let mut nb2 = obs.clone();
    nb2.neighbors[0].id = DeputyId(3);
    assert!(g.crosses_announced(&obs, &heard(2, 1), DeputyId(2)));
    assert!(!g.crosses_announced(&nb2, &heard(2, 3), DeputyId(2)));
    let k = heard(2, 1);
    let _ = g.thrust(&obs, &k, DeputyId(2));
    assert!(!g.crosses_announced(&obs, &k, DeputyId(2)));
    let t = g.target.as_ref().expect("a target");
    assert!(t.r_hill_m != c.r_hill_m || t.viewpoint != Some(c.viewpoint));
}

#[test]
fn an_intent_that_is_not_finite_is_rejected() {
    let sc = Scenario::default();
    let mut k = Knowledge::new(DeputyId(2), sc.inspection.points, 0);
    let r = Vector3::new(f64::NAN, 0.0, 0.0);
    assert!(!k.receive(announce(1, 3, r, 600.0)));
    assert!(!k.receive(announce(1, 3, Vector3::zeros(), f64::INFINITY)));
    assert_eq!(k.rejected_messages, 2);
    k.advance(1);
    assert!(k.peer(DeputyId(1)).is_none());
}

#[test]
fn a_deputy_nearest_to_no_viewpoint_holds_where_it_is_and_claims_none() {
    let sc = Scenario::default();
    let mut g = Guidance::baseline(&sc);
    // Out beyond viewpoint 0, drifting away at 0.2 m/s, with a
    // neighbour parked on every viewpoint: none is this deputy's.
    let out = g.viewpoints[0].normalize();
    let r = 2.0 * g.viewpoints[0];
    let mut obs = crate::observation::test_observation(1, r, 0.2 * out);
    obs.neighbors = g
        .viewpoints
        .iter()
        .enumerate()
        .map(|(k, vp)| crate::observation::Neighbor {
            id: DeputyId(10 + k as u32),
            r_hill_m: *vp,
            v_hill_mps: Vector3::zeros(),
        })
        .collect();
    let know = Knowledge::new(DeputyId(1), sc.inspection.points, 0);
    assert!(g
        .candidates(&obs, &know, DeputyId(1), &[g.hop_time_s], SunCheck::Off)
        .is_empty());
    let u = g.thrust(&obs, &know, DeputyId(1));
    let t = g.target.as_ref().expect("a hold, not a drift");
    assert_eq!(t.viewpoint, None);
    assert_eq!(t.r_hill_m, r);
    assert_eq!(t.arrival_t_s, obs.t_s + g.hop_time_s);
    // It brakes the outward drift, and yields to no claim.
    assert!(u.dot(&out) < 0.0, "{u:?}");
    assert!(!g.yields(&obs, &know, DeputyId(1)));
}

#[test]
fn of_two_claims_on_one_viewpoint_the_later_one_yields() {
    let sc = Scenario::default();
    let mut g = Guidance::baseline(&sc);
    let vp = 12u16;
    let heading = |g: &mut Guidance, arrival_t_s: f64| {
        g.target = Some(Target {
            viewpoint: Some(vp),
            r_hill_m: g.viewpoints[usize::from(vp)],
            arrival_t_s,
        });
    };
    let start = g.viewpoints[18];
    let obs = crate::observation::test_observation(10, start, Vector3::zeros());
    let know = |me: u32, peer: u32, arrival_t_s: f64| {
        let mut k = Knowledge::new(DeputyId(me), sc.inspection.points, 0);
        assert!(k.receive(claim(peer, vp, arrival_t_s)));
        k.advance(10);
        k
    };
    // The same arrival: the lower id keeps it.
    heading(&mut g, 600.0);
    assert!(g.yields(&obs, &know(2, 1, 600.0), DeputyId(2)));
    assert!(!g.yields(&obs, &know(1, 2, 600.0), DeputyId(1)));
    // Otherwise the earlier arrival keeps it, whatever the ids.
    assert!(g.yields(&obs, &know(1, 2, 590.0), DeputyId(1)));
    assert!(!g.yields(&obs, &know(2, 1, 610.0), DeputyId(2)));
    // A claim already over, or on another viewpoint, takes nothing.
    assert!(!g.yields(&obs, &know(2, 1, 5.0), DeputyId(2)));
    let mut other = Knowledge::new(DeputyId(2), sc.inspection.points, 0);
    assert!(other.receive(claim(1, vp + 1, 600.0)));
    other.advance(10);
    assert!(!g.yields(&obs, &other, DeputyId(2)));
    // Yielding, the deputy flies somewhere else (or holds where it is),
    // and then claims nothing to yield.
    let k = know(2, 1, 600.0);
    let _ = g.thrust(&obs, &k, DeputyId(2));
    let t = g.target.as_ref().expect("a target");
    assert!(t.viewpoint != Some(vp) || t.r_hill_m != g.viewpoints[usize::from(vp)]);
    assert!(!g.yields(&obs, &k, DeputyId(2)));
    // Not yielding, it keeps its target.
    heading(&mut g, 600.0);
    let k = know(1, 2, 600.0);
    let _ = g.thrust(&obs, &k, DeputyId(1));
    assert_eq!(g.target.as_ref().and_then(|t| t.viewpoint), Some(vp));
}

#[test]
fn the_planners_keep_the_whole_transfer_out_of_the_sun_cone_when_they_can() {
    // A hop whose viewpoint is clear of the cone on arrival can still
    // cross it on the way; the RTA would then bend it every tick. Both
    // planners' first candidate set (SunCheck::Path) drops those; the
    // learned planner's fallback (SunCheck::Arrival) keeps them.
    let sc = Scenario::default();
    let g = Guidance::baseline(&sc);
    let know = Knowledge::new(DeputyId(1), sc.inspection.points, 0);
    let hop = [g.hop_time_s];
    let mut crossing_dropped = 0;
    for start in g.viewpoints.iter() {
        let obs = crate::observation::test_observation(10, *start, Vector3::zeros());
        let arrival = g.candidates(&obs, &know, DeputyId(1), &hop, SunCheck::Arrival);
        let path = g.candidates(&obs, &know, DeputyId(1), &hop, SunCheck::Path);
        let crosses = |c: &Candidate| {
            let v = transfer_velocity(g.n, start, &c.r_hill_m, c.hop_s).expect("a transfer");
            let x0 = state6(start, &v);
            (1..=300).any(|k| {
                let t = c.hop_s * k as f64 / 300.0;
                let r = free_drift(g.n, &x0, t).fixed_rows::<3>(0).into_owned();
                r.angle(&-g.predict(&obs, t).1) < 0.9 * SUN_CONE_MARGIN_DEG.to_radians()
            })
        };
        let learned = [SunCheck::Path, SunCheck::Arrival];
        let first = g.first_candidates(&obs, &know, DeputyId(1), &hop, &learned);
        let ids = |cs: &[Candidate]| cs.iter().map(|c| c.viewpoint).collect::<Vec<_>>();
        assert_eq!(
            ids(&first),
            ids(if path.is_empty() { &arrival } else { &path })
        );
        for c in &path {
            assert!(arrival.iter().any(|a| a.viewpoint == c.viewpoint));
            assert!(!crosses(c), "viewpoint {} crosses the cone", c.viewpoint);
        }
        crossing_dropped += arrival
            .iter()
            .filter(|a| !path.iter().any(|c| c.viewpoint == a.viewpoint) && crosses(a))
            .count();
    }
    assert!(
        crossing_dropped > 0,
        "no hop crossed the cone: the test shows nothing"
    );
}
