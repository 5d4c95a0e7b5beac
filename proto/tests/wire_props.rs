//! Property tests of the wire format: every message round-trips, and no
//! byte string (random, truncated, or with a flipped header) can panic the
//! decoder.

use halo_proto::actuator::ActuatorCommand;
use halo_proto::command::{
    Answer, Command, CommandBody, CommandOutcome, ConstraintReport, FuelLimitReport, NoAnswer,
    Outcome, OverrideCommand, ParamReport, Refusal, RtaReport, Snapshot,
};
use halo_proto::downlink::{Downlink, Record};
use halo_proto::fleet::{FleetMessage, Intent, RtaAdvert};
use halo_proto::health::{Heartbeat, LinkState, LinkView, Node};
use halo_proto::operator::{
    DeputyStatus, FleetStatus, HistoryRow, OperatorRequest, StationAnswer, StationQuery,
    TimelineRow,
};
use halo_proto::sensors::{NeighborState, Sensors};
use halo_proto::sim::{
    DeputyLink, DeputyProgress, EndReason, JoinCheck, JoinVerdict, SimEnd, SimStatus,
};
use halo_proto::telemetry::{BindingConstraint, RtaEvent, Telemetry};
use halo_proto::{decode, encode, ControllerKind, DecodeError, DeputyId, Message};
use proptest::prelude::*;

fn f() -> impl Strategy<Value = f64> {
    -1e6f64..1e6
}
fn v3() -> impl Strategy<Value = [f64; 3]> {
    [f(), f(), f()]
}
fn v4() -> impl Strategy<Value = [f64; 4]> {
    [f(), f(), f(), f()]
}
fn id() -> impl Strategy<Value = DeputyId> {
    any::<u32>().prop_map(DeputyId)
}
fn controller() -> impl Strategy<Value = ControllerKind> {
    prop_oneof![
        Just(ControllerKind::Baseline),
        Just(ControllerKind::None),
        Just(ControllerKind::Nncs),
        Just(ControllerKind::Nmt),
        Just(ControllerKind::Adversarial)
    ]
}

prop_compose! {
    fn sensors()(deputy in id(), tick in any::<u64>(), t_s in f(), dt_s in f(),
        r in v3(), v in v3(), q in v4(), w in v3(), wheel in v3(), qc in v4(), wc in v3(), sun in v3(),
        new_points in prop::collection::vec(any::<u16>(), 0..120),
        neighbors in prop::collection::vec((id(), v3(), v3()), 0..6),
        dv in f(), temp in f(), batt in f()) -> Sensors {
        Sensors { deputy, tick, t_s, dt_s, r_hill_m: r, v_hill_mps: v, q_body_to_hill: q,
            w_body_radps: w, wheel_speed_radps: wheel, q_chief_to_hill: qc, w_chief_body_radps: wc,
            sun_hill: sun, new_points,
            neighbors: neighbors.into_iter().map(|(id, r_hill_m, v_hill_mps)| NeighborState { id, r_hill_m, v_hill_mps }).collect(),
            delta_v_used_mps: dv, temperature_k: temp, battery_j: batt, battery_capacity_j: batt.abs() + 1.0 }
    }
}
prop_compose! {
    fn actuator()(deputy in id(), tick in any::<u64>(), u in v3(), tau in v3(), tag in any::<[u8; 32]>()) -> ActuatorCommand {
        ActuatorCommand { deputy, tick, thrust_hill_n: u, torque_body_nm: tau, tag }
    }
}
fn override_command() -> impl Strategy<Value = OverrideCommand> {
    prop_oneof![
        Just(OverrideCommand::Hold),
        Just(OverrideCommand::Park),
        Just(OverrideCommand::Abort),
        v3().prop_map(|r_hill_m| OverrideCommand::Goto { r_hill_m }),
        v3().prop_map(|dv_hill_mps| OverrideCommand::Burn { dv_hill_mps }),
    ]
}
prop_compose! {
    fn telemetry()(deputy in id(), tick in any::<u64>(), t_s in f(), r in v3(), v in v3(), dv in f(),
        own in any::<u32>(), cov in 0.0f64..1.0, controller in controller(),
        target in prop::option::of(any::<u16>()), late in any::<u64>(), bad in any::<u64>(),
        (n, parked, over) in (any::<u64>(), any::<bool>(), prop::option::of(override_command())), names in prop::collection::vec("[a-z_]{1,16}", 0..4),
        links in prop::collection::vec((node(), link_state(), prop::option::of(f()), 0.0f64..1.0), 0..5)) -> Telemetry {
        Telemetry { deputy, tick, t_s, r_hill_m: r, v_hill_mps: v, delta_v_used_mps: dv,
            points_seen_own: own, coverage_known: cov, controller, target_viewpoint: target,
            late_fleet_messages: late, malformed_messages: bad, rta_interventions: n, rta_last_binding: names,
            links: links.into_iter().map(|(peer, state, silent_s, missing)| LinkView { peer, state, silent_s, missing }).collect(),
            parked, policy: format!("{controller}"), overriding: over }
    }
}
fn node() -> impl Strategy<Value = Node> {
    prop_oneof![Just(Node::Ground), id().prop_map(Node::Deputy)]
}
fn link_state() -> impl Strategy<Value = LinkState> {
    prop_oneof![
        Just(LinkState::Nominal),
        Just(LinkState::Degraded),
        Just(LinkState::Lost)
    ]
}
prop_compose! {
    fn downlink()(deputy in id(), boot in any::<u64>(), seq in any::<u64>(), dropped in any::<u64>(),
        oldest in any::<u64>(), t in telemetry(), e in rta_event(), which in any::<bool>()) -> Downlink {
        Downlink { deputy, boot, seq, dropped, oldest, record: if which { Record::Telemetry(t) } else { Record::Rta(e) } }
    }
}
prop_compose! {
    fn heartbeat()(from in node(), seq in any::<u64>(), t_s in f(), hears in prop::collection::vec(node(), 0..8), safe_mode in any::<bool>()) -> Heartbeat {
        Heartbeat { from, seq, t_s, hears, acks: Vec::new(), safe_mode }
    }
}
prop_compose! {
    fn rta_event()(deputy in id(), tick in any::<u64>(), t_s in f(), intervened in any::<bool>(),
        binding in prop::collection::vec(("[a-z_()0-9]{1,20}", f(), f()), 0..5), ud in v3(), ua in v3(),
        fallback in prop::option::of("[ -~]{0,40}"), us in f()) -> RtaEvent {
        RtaEvent { deputy, tick, t_s, intervened,
            binding: binding.into_iter().map(|(name, h, slack)| BindingConstraint { name, h, slack }).collect(),
            u_des_n: ud, u_act_n: ua, fallback, solve_time_us: us }
    }
}
prop_compose! {
    fn command()(seq in any::<u64>(), request in any::<u64>(), c in controller(), which in 0u8..9, name in "[a-z_]{1,16}", v in f(), on in any::<bool>(), o in override_command()) -> Command {
        let body = match which {
            0 => CommandBody::SetController(c),
            1 => CommandBody::RtaSetEnabled { constraint: name, enabled: on },
            2 => CommandBody::RtaSetParam { constraint: name.clone(), param: name, value: v },
            3 => CommandBody::RtaSetPriority { order: vec![name.clone(), name] },
            4 => CommandBody::Snapshot,
            5 => CommandBody::SetPolicy { name },
            6 => CommandBody::Override(o),
            7 => CommandBody::Release,
            _ => CommandBody::RtaShow,
        };
        Command { seq, request, body }
    }
}
prop_compose! {
    fn request()(deputy in id(), c in command(), timeout_ms in any::<u32>()) -> OperatorRequest {
        OperatorRequest { request: c.request, deputy, body: c.body, timeout_ms }
    }
}
fn names() -> impl Strategy<Value = Vec<String>> {
    prop::collection::vec("[a-z_]{1,16}", 0..5)
}
fn refusal() -> impl Strategy<Value = Refusal> {
    let name = || "[a-z_()0-9]{1,20}";
    prop_oneof![
        Just(Refusal::RtaOff),
        (name(), names())
            .prop_map(|(constraint, known)| Refusal::UnknownConstraint { constraint, known }),
        (name(), name(), names()).prop_map(|(constraint, param, known)| {
            Refusal::UnknownParameter {
                constraint,
                param,
                known,
            }
        }),
        (name(), name(), f(), "[ -~]{0,8}", f(), f(), f()).prop_map(
            |(constraint, param, value, unit, min, max, kept)| {
                Refusal::OutOfRange {
                    constraint,
                    param,
                    value,
                    unit,
                    min,
                    max,
                    kept,
                }
            }
        ),
        name().prop_map(|constraint| Refusal::HardConstraint { constraint }),
        (names(), names()).prop_map(|(expected, got)| Refusal::BadPriority { expected, got }),
        (any::<u64>(), any::<u64>())
            .prop_map(|(seq, last_applied)| Refusal::Duplicate { seq, last_applied }),
        (controller(), "[ -~]{0,60}")
            .prop_map(|(controller, reason)| Refusal::ControllerUnavailable { controller, reason }),
        Just(Refusal::Busy),
        "[ -~]{0,40}".prop_map(|reason| Refusal::Unsupported { reason }),
        ("[a-z]{1,10}", "[ -~]{0,40}")
            .prop_map(|(name, reason)| Refusal::PolicyUnavailable { name, reason }),
        "[ -~]{0,40}".prop_map(|reason| Refusal::BadOverride { reason }),
        Just(Refusal::NothingToRelease),
    ]
}
prop_compose! {
    fn report()(set in "[a-z0-9-]{1,16}",
        cs in prop::collection::vec(("[a-z_]{1,20}", any::<bool>(), any::<bool>(), prop::option::of(1u32..20), "[ -~]{0,80}",
            prop::collection::vec(("[a-z_0-9]{1,16}", "[ -~]{0,8}", f(), f(), f(), f(), "[ -~]{0,40}"), 0..6)), 0..15),
        guard in any::<bool>(), fuel in (any::<bool>(), f(), any::<bool>())) -> RtaReport {
        RtaReport {
            set,
            constraints: cs.into_iter().map(|(name, hard, enabled, rank, help, ps)| ConstraintReport {
                name, hard, enabled, rank, help,
                params: ps.into_iter().map(|(name, unit, value, default, min, max, doc)| ParamReport { name, unit, value, default, min, max, doc }).collect(),
            }).collect(),
            sampled_data_guard: guard,
            fuel_limit: FuelLimitReport { enabled: fuel.0, budget_mps: fuel.1, latched: fuel.2 },
        }
    }
}
fn typed_outcome() -> impl Strategy<Value = Outcome> {
    prop_oneof![
        Just(Outcome::Applied(None)),
        report().prop_map(|r| Outcome::Applied(Some(Answer::RtaConfig(r)))),
        (
            prop::option::of(telemetry()),
            prop::option::of(report()),
            prop::option::of(any::<u64>()),
            any::<u64>()
        )
            .prop_map(|(telemetry, rta, last_applied_seq, commands_answered)| {
                Outcome::Applied(Some(Answer::Snapshot(Box::new(Snapshot {
                    telemetry,
                    rta,
                    last_applied_seq,
                    commands_answered,
                }))))
            }),
        refusal().prop_map(Outcome::Refused),
        (id(), any::<u32>()).prop_map(|(deputy, waited_ms)| Outcome::NoAnswer(NoAnswer::Timeout {
            deputy,
            waited_ms
        })),
        "[ -~]{0,60}".prop_map(|reason| Outcome::NoAnswer(NoAnswer::NotSent { reason })),
        Just(Outcome::NoAnswer(NoAnswer::StationStopped)),
    ]
}
prop_compose! {
    fn outcome()(deputy in id(), seq in any::<u64>(), outcome in typed_outcome()) -> CommandOutcome {
        CommandOutcome { deputy, seq, outcome }
    }
}
prop_compose! {
    fn fleet()(from in id(), tick in any::<u64>(),
        intent in prop::option::of((any::<u16>(), v3(), f())),
        seen in prop::collection::vec(any::<u16>(), 0..120),
        rta in prop::option::of(("[a-z0-9-]{0,16}", any::<bool>(), any::<bool>(), any::<bool>()))) -> FleetMessage {
        FleetMessage { from, tick,
            intent: intent.map(|(viewpoint, r_target_hill_m, arrival_t_s)| Intent { viewpoint, r_target_hill_m, arrival_t_s }),
            seen_points: seen,
            rta: rta.map(|(set, deputy_barrier, fuel_latched, fallback)| RtaAdvert { set, deputy_barrier, fuel_latched, fallback }) }
    }
}
prop_compose! {
    fn status()(tick in any::<u64>(), t_s in f(), max in f(), cov in 0.0f64..1.0, col in any::<u32>(),
        deps in prop::collection::vec((id(), 0u8..3, f(), any::<u32>()), 0..8)) -> SimStatus {
        SimStatus { tick, t_s, max_time_s: max, coverage_fraction: cov, collisions: col,
            deputies: deps.into_iter().map(|(id, l, dv, p)| DeputyProgress { id,
                link: [DeputyLink::Live, DeputyLink::Late, DeputyLink::Lost][l as usize],
                delta_v_mps: dv, points_inspected: p }).collect() }
    }
}
prop_compose! {
    fn end()(r in 0u8..4, tick in any::<u64>(), t_s in f()) -> SimEnd {
        SimEnd { reason: [EndReason::CoverageReached, EndReason::MaxTime, EndReason::Stopped, EndReason::NoDeputies][r as usize], tick, t_s }
    }
}

fn roundtrip<M: Message + PartialEq + std::fmt::Debug>(m: &M) {
    let bytes = encode(m).expect("encode");
    let back: M = decode(&bytes).expect("decode");
    assert_eq!(&back, m);
    // Every strict prefix is an error, never a panic and never a message.
    for cut in 0..bytes.len() {
        assert!(decode::<M>(&bytes[..cut]).is_err(), "prefix {cut} decoded");
    }
}

/// Decode `bytes` as every message type; none may panic.
fn decode_all(bytes: &[u8]) {
    let _ = decode::<Sensors>(bytes);
    let _ = decode::<ActuatorCommand>(bytes);
    let _ = decode::<Telemetry>(bytes);
    let _ = decode::<Command>(bytes);
    let _ = decode::<FleetMessage>(bytes);
    let _ = decode::<SimStatus>(bytes);
    let _ = decode::<SimEnd>(bytes);
    let _ = decode::<RtaEvent>(bytes);
    let _ = decode::<OperatorRequest>(bytes);
    let _ = decode::<CommandOutcome>(bytes);
    let _ = decode::<Heartbeat>(bytes);
    let _ = decode::<Downlink>(bytes);
    let _ = decode::<JoinCheck>(bytes);
    let _ = decode::<JoinVerdict>(bytes);
    let _ = decode::<StationQuery>(bytes);
    let _ = decode::<StationAnswer>(bytes);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test] fn sensors_roundtrip(m in sensors()) { roundtrip(&m) }
    #[test] fn actuator_roundtrip(m in actuator()) { roundtrip(&m) }
    #[test] fn telemetry_roundtrip(m in telemetry()) { roundtrip(&m) }
    #[test] fn command_roundtrip(m in command()) { roundtrip(&m) }
    #[test] fn fleet_roundtrip(m in fleet()) { roundtrip(&m) }
    #[test] fn status_roundtrip(m in status()) { roundtrip(&m) }
    #[test] fn end_roundtrip(m in end()) { roundtrip(&m) }
    #[test] fn rta_event_roundtrip(m in rta_event()) { roundtrip(&m) }
    #[test] fn request_roundtrip(m in request()) { roundtrip(&m) }
    #[test] fn outcome_roundtrip(m in outcome()) { roundtrip(&m) }
    #[test] fn heartbeat_roundtrip(m in heartbeat()) { roundtrip(&m) }
    #[test] fn downlink_roundtrip(m in downlink()) { roundtrip(&m) }
    #[test] fn station_roundtrip(d in id(), since in prop::option::of(f()), t in telemetry(), e in rta_event(), c in command(),
        name in "[ -~]{0,20}", left in any::<u64>()) {
        roundtrip(&StationQuery::Status);
        roundtrip(&StationQuery::History);
        roundtrip(&StationQuery::Timeline { deputy: Some(d), since_t_s: since });
        let status = DeputyStatus {
            id: d.0, mode: name.clone(), overriding: t.overriding, policy: Some(t.policy.clone()), t_s: Some(t.t_s), r_hill_m: Some(t.r_hill_m),
            range_m: since, speed_mps: since, delta_v_used_mps: Some(t.delta_v_used_mps), delta_v_budget_mps: since,
            points_seen_own: Some(t.points_seen_own), coverage_fleet: Some(t.coverage_known), rta_stepped_in_last_60_s: 3,
            rta_intervened_ticks: Some(t.rta_interventions), rta_binding: t.rta_last_binding.clone(),
            ground_link: LinkState::Degraded, links: t.links.clone(), telemetry_records: left, records_missing: left / 2,
        };
        roundtrip(&StationAnswer::Status(FleetStatus { deputies: vec![status], station_up_s: t.t_s }));
        let row = TimelineRow { deputy: d.0, t_s: e.t_s, intervened: e.intervened, binding: e.binding.clone(),
            correction_n: e.solve_time_us, fallback: e.fallback.clone() };
        roundtrip(&StationAnswer::Timeline { rows: vec![row], left_off: left });
        let h = HistoryRow { seq: c.seq, request: c.request, operator: name.clone(), deputy: d.0, sent_unix_s: t.t_s,
            sent_at_t_s: since, command: c.body, status: name, reason: None, sends: 2, late_status: Some("applied".into()) };
        roundtrip(&StationAnswer::History { rows: vec![h], left_off: left });
    }
    #[test] fn join_roundtrip(deputy in id(), toml in "[ -~\n]{0,200}", accepted in any::<bool>(), d in names()) {
        roundtrip(&JoinCheck { deputy, scenario_toml: toml });
        roundtrip(&JoinVerdict { accepted, differences: d });
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        decode_all(&bytes);
    }

    #[test]
    fn random_bodies_behind_a_valid_header_never_panic(kind in 0u8..18, body in prop::collection::vec(any::<u8>(), 0..512)) {
        let mut bytes = vec![b'H', b'L'];
        bytes.extend_from_slice(&halo_proto::PROTOCOL_VERSION.to_le_bytes());
        bytes.push(kind);
        bytes.extend_from_slice(&body);
        decode_all(&bytes);
    }

    #[test]
    fn mutated_messages_never_panic(m in sensors(), pos in any::<prop::sample::Index>(), byte in any::<u8>()) {
        let mut bytes = encode(&m).unwrap();
        let i = pos.index(bytes.len());
        bytes[i] = byte;
        decode_all(&bytes);
    }
}

#[test]
fn header_errors_are_specific() {
    let m = SimEnd {
        reason: EndReason::MaxTime,
        tick: 3,
        t_s: 3.0,
    };
    let good = encode(&m).unwrap();
    let mut v = good.clone();
    v[2] = 99;
    assert!(matches!(
        decode::<SimEnd>(&v),
        Err(DecodeError::VersionMismatch { theirs: 99, .. })
    ));
    let mut v = good.clone();
    v[0] = b'X';
    assert!(matches!(
        decode::<SimEnd>(&v),
        Err(DecodeError::BadMagic { .. })
    ));
    assert!(matches!(
        decode::<Sensors>(&good),
        Err(DecodeError::WrongKind { .. })
    ));
    let mut v = good.clone();
    v.push(0);
    assert!(matches!(
        decode::<SimEnd>(&v),
        Err(DecodeError::Trailing { extra: 1, .. })
    ));
    assert!(matches!(
        decode::<SimEnd>(&good[..3]),
        Err(DecodeError::Truncated { len: 3 })
    ));
    // A version mismatch message tells the operator what to do.
    let err = DecodeError::VersionMismatch { ours: 1, theirs: 2 }.to_string();
    assert!(err.contains("v2") && err.contains("v1"), "{err}");
}

#[test]
fn huge_length_prefix_is_refused_without_allocating() {
    // Sensors starts with deputy (u32 varint), tick, floats...; a fleet message
    // with a forged 2^60 element vector must fail cleanly.
    let mut bytes = vec![b'H', b'L'];
    bytes.extend_from_slice(&halo_proto::PROTOCOL_VERSION.to_le_bytes());
    bytes.push(FleetMessage::KIND);
    bytes.push(1); // from
    bytes.push(1); // tick
    bytes.push(0); // intent: None
    bytes.push(0xFF); // u64 varint marker
    bytes.extend_from_slice(&(1u64 << 60).to_le_bytes());
    assert!(decode::<FleetMessage>(&bytes).is_err());
}

/// A journal of a long flight is larger than any other message: the
/// outcome carrying it has the larger bound, every other message the
/// usual one.
#[test]
fn a_large_journal_travels_in_an_outcome_and_nothing_else_may_be_as_large() {
    use halo_proto::journal::{FswInput, FswJournal};
    let msg = FleetMessage {
        from: DeputyId(2),
        tick: 7,
        intent: None,
        seen_points: (0..100).collect(),
        rta: None,
    };
    let journal = FswJournal {
        deputy: DeputyId(1),
        controller: ControllerKind::Baseline,
        inputs: vec![FswInput::Fleet(msg.clone()); 20_000],
    };
    let o = CommandOutcome {
        deputy: DeputyId(1),
        seq: 3,
        outcome: Outcome::Applied(Some(Answer::Journal(Box::new(journal)))),
    };
    let bytes = encode(&o).unwrap();
    assert!(
        bytes.len() > halo_proto::wire::MAX_BODY_BYTES,
        "{} bytes",
        bytes.len()
    );
    assert_eq!(decode::<CommandOutcome>(&bytes).unwrap(), o);
    // The same size as a fleet message is refused before it is read.
    let mut big = encode(&msg).unwrap();
    big.resize(halo_proto::wire::MAX_BODY_BYTES + 100, 0);
    assert!(matches!(
        decode::<FleetMessage>(&big),
        Err(DecodeError::TooLarge { limit, .. }) if limit == halo_proto::wire::MAX_BODY_BYTES
    ));
}
