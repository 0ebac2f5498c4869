//! The stop's trust rules, tried as an attacker would.

use super::*;
use proptest::prelude::*;

const BANK: &str = "test";

fn operator() -> OperatorSecret {
    OperatorSecret::from_seed([7; 32])
}

fn keys() -> OperatorKeys {
    let op = operator();
    OperatorKeys::new(BANK, [("alice", op.public_hex().as_str())]).unwrap()
}

fn release(lifts: &[u64], nonce: u64) -> StopRelease {
    StopRelease::sign(BANK, lifts.iter().map(|&i| StopId(i)).collect(), nonce, 100.0, "alice", &operator())
}

fn stopped(ids: &[u64]) -> StopBook {
    let mut b = StopBook::new();
    for &i in ids {
        b.press(StopId(i)).unwrap();
    }
    b
}

#[test]
fn a_press_always_engages_and_a_signed_release_naming_it_lifts_it() {
    let mut b = StopBook::new();
    assert_eq!(b.press(StopId(1)), Ok(StopChange::Engaged));
    assert_eq!(b.press(StopId(1)), Ok(StopChange::None), "heard again");
    assert_eq!(b.press(StopId(2)), Ok(StopChange::None), "one more, still engaged");
    assert_eq!(b.latch().in_force, vec![StopId(1), StopId(2)]);
    assert_eq!(b.release(&release(&[2, 1], 9), &keys()), Ok(StopChange::Released));
    assert!(!b.engaged());
    assert_eq!(b.latch().releases.len(), 1, "the release is passed on as signed");
}

#[test]
fn a_release_unsigned_forged_altered_or_for_another_bank_lifts_nothing() {
    let keys = keys();
    let mut b = stopped(&[1]);
    let mut unknown = release(&[1], 1);
    unknown.operator = "mallory".into();
    assert_eq!(b.release(&unknown, &keys), Err(StopIgnored::UnknownOperator));
    let mut altered = release(&[1], 2);
    altered.lifts.push(StopId(5));
    assert_eq!(b.release(&altered, &keys), Err(StopIgnored::BadSignature));
    let mut truncated = release(&[1], 3);
    truncated.signature.pop();
    assert_eq!(b.release(&truncated, &keys), Err(StopIgnored::BadSignature));
    let other_bank = StopRelease::sign("other", vec![StopId(1)], 4, 100.0, "alice", &operator());
    assert_eq!(b.release(&other_bank, &keys), Err(StopIgnored::BadSignature));
    let mallory = OperatorSecret::from_seed([9; 32]);
    let forged = StopRelease::sign(BANK, vec![StopId(1)], 5, 100.0, "alice", &mallory);
    assert_eq!(b.release(&forged, &keys), Err(StopIgnored::BadSignature));
    assert_eq!(b.release(&release(&[1], 6), &OperatorKeys::none(BANK)), Err(StopIgnored::UnknownOperator), "a bank with no operators");
    assert!(b.engaged());
}

#[test]
fn a_replayed_release_lifts_neither_again_nor_a_new_press() {
    let keys = keys();
    let mut b = stopped(&[1]);
    let r = release(&[1], 7);
    b.release(&r, &keys).unwrap();
    b.press(StopId(2)).unwrap();
    assert_eq!(b.release(&r, &keys), Err(StopIgnored::Replayed));
    // The same lifts under a fresh nonce: still not the new press.
    assert_eq!(b.release(&release(&[1], 8), &keys), Err(StopIgnored::LeavesStopInForce(StopId(2))));
    assert!(b.engaged());
}

#[test]
fn a_lifted_press_heard_late_does_not_re_engage_and_a_new_press_does() {
    let keys = keys();
    let mut b = stopped(&[1]);
    b.release(&release(&[1], 1), &keys).unwrap();
    assert_eq!(b.press(StopId(1)), Err(StopIgnored::AlreadyLifted(StopId(1))));
    assert!(!b.engaged());
    assert_eq!(b.press(StopId(3)), Ok(StopChange::Engaged));
}

#[test]
fn a_relayed_latch_engages_but_its_senders_word_never_lifts() {
    let keys = keys();
    let mut b = stopped(&[1]);
    // The sender says "no stop": nothing changes.
    assert_eq!(b.relayed(&StopLatch::NEVER, &keys), (StopChange::None, None));
    assert!(b.engaged());
    // The sender's stop engages a participant that had none.
    let mut other = StopBook::new();
    assert_eq!(other.relayed(b.latch(), &keys), (StopChange::Engaged, None));
    // A forged release carried in a heartbeat is refused, counted.
    let mut forged = release(&[1], 4);
    forged.signature[0] ^= 1;
    let carrying = StopLatch { in_force: vec![], releases: vec![forged] };
    assert_eq!(b.relayed(&carrying, &keys), (StopChange::None, Some(StopIgnored::BadSignature)));
    assert!(b.engaged());
}

#[test]
fn a_relayed_operators_release_lifts_as_if_heard_directly_and_counts_once() {
    let keys = keys();
    let mut first = stopped(&[1]);
    first.release(&release(&[1], 11), &keys).unwrap();
    let mut late = stopped(&[1]);
    assert_eq!(late.relayed(first.latch(), &keys), (StopChange::Released, None));
    assert_eq!(late.relayed(first.latch(), &keys), (StopChange::None, None), "passed on again: nothing");
    // One that pressed again after the operator looked keeps its stop, and
    // counts the refusal once however often the release is passed on.
    let mut pressed_since = stopped(&[1, 2]);
    assert_eq!(pressed_since.relayed(first.latch(), &keys), (StopChange::None, Some(StopIgnored::LeavesStopInForce(StopId(2)))));
    assert_eq!(pressed_since.relayed(first.latch(), &keys), (StopChange::None, None));
    assert!(pressed_since.engaged());
}

#[test]
fn a_participant_that_missed_several_releases_learns_them_in_order() {
    let keys = keys();
    let mut seen = stopped(&[1]);
    seen.release(&release(&[1], 1), &keys).unwrap();
    seen.press(StopId(2)).unwrap();
    seen.release(&release(&[2], 2), &keys).unwrap();
    let mut missed = stopped(&[1]);
    assert_eq!(missed.relayed(seen.latch(), &keys), (StopChange::Released, None));
    assert_eq!(missed.press(StopId(2)), Err(StopIgnored::AlreadyLifted(StopId(2))), "the second press was lifted too");
}

#[test]
fn presses_past_the_cap_are_stood_for_by_an_id_that_changes_with_each_so_an_older_release_lifts_none() {
    let keys = keys();
    let ids: Vec<u64> = (1..=MAX_STOPS_IN_FORCE as u64 + 5).collect();
    let mut b = stopped(&ids);
    assert_eq!(b.latch().in_force.len(), MAX_STOPS_IN_FORCE + 1, "the cap's presses and one overflow id");
    let overflow = *b.latch().in_force.iter().find(|i| i.0 >> 63 == 1).expect("the overflow id");
    let named: Vec<u64> = (1..=MAX_STOPS_IN_FORCE as u64).collect();
    assert_eq!(b.release(&release(&named, 1), &keys), Err(StopIgnored::LeavesStopInForce(overflow)));
    // The operator looks (every id in force) and signs; meanwhile one more press lands.
    let seen: Vec<u64> = b.latch().in_force.iter().map(|i| i.0).collect();
    assert_eq!(b.press(StopId(999)), Ok(StopChange::None));
    assert!(!b.latch().in_force.contains(&overflow), "a new press, a new overflow id");
    assert!(b.press(StopId(999)).is_ok() && b.latch().in_force.len() == MAX_STOPS_IN_FORCE + 1, "a repeat changes nothing");
    assert!(matches!(b.release(&release(&seen, 2), &keys), Err(StopIgnored::LeavesStopInForce(_))), "the late press was lifted unseen");
    let now: Vec<u64> = b.latch().in_force.iter().map(|i| i.0).collect();
    assert_eq!(b.release(&release(&now, 3), &keys), Ok(StopChange::Released));
    assert_eq!(b.press(StopId(999)), Err(StopIgnored::AlreadyLifted(StopId(999))), "the presses it stood for are lifted");
}

#[test]
fn an_agent_that_knows_nothing_learns_the_stop_from_a_press_or_a_latch_never_from_a_release() {
    let keys = keys();
    let mut known = None;
    assert_eq!(learn_stop(&mut known, StopHeard::Release(&release(&[1], 1)), &keys), (StopChange::None, None));
    assert!(known.is_none(), "a valid release cannot say that no other stop is in force");
    let mut forged = release(&[1], 2);
    forged.signature[1] ^= 1;
    assert_eq!(learn_stop(&mut known, StopHeard::Release(&forged), &keys), (StopChange::None, Some(StopIgnored::BadSignature)));
    assert!(known.is_none());
    assert_eq!(learn_stop(&mut known, StopHeard::Relayed(&StopLatch::NEVER), &keys).0, StopChange::None);
    assert!(known.as_ref().is_some_and(|b| !b.engaged()), "the coordinator's latch says none is in force");
    let mut known = None;
    assert_eq!(learn_stop(&mut known, StopHeard::Press(StopId(3)), &keys).0, StopChange::Engaged);
    assert!(known.as_ref().is_some_and(StopBook::engaged));
}

#[test]
fn keys_parse_from_hex_and_bad_ones_say_why() {
    let op = operator();
    assert_eq!(OperatorSecret::from_hex(&format!(" {}\n", op.to_hex())).unwrap().public_hex(), op.public_hex());
    assert_eq!(OperatorKeys::new(BANK, [("a", "12")]), Err((0, KeyError::NotHex { found: 2 })));
    let zz = "z".repeat(64);
    assert!(matches!(OperatorKeys::new(BANK, [("a", zz.as_str())]), Err((0, KeyError::NotHex { .. }))));
    let pk = op.public_hex();
    assert_eq!(OperatorKeys::new(BANK, [("a", pk.as_str()), ("a", pk.as_str())]), Err((1, KeyError::Duplicate("a".into()))));
    assert!(!format!("{op:?}").contains(&op.to_hex()), "a secret is never printed");
}

/// One step of the property test: what a participant hears.
#[derive(Debug, Clone)]
enum Heard {
    /// A new press.
    Press,
    /// A copy of an earlier press (a late relay, a repeat).
    OldPress(usize),
    /// The operator's release of the stops it saw in force `lag` steps ago
    /// (its snapshot of the two participants' latches, then signed).
    Release { lag: usize },
    /// A release with a bad signature, naming everything ever pressed.
    Forged,
    /// A release by a key the bank does not know.
    Unknown,
    /// An earlier verified release again.
    Replay(usize),
    /// The other participant's latch (which heard only some of the traffic).
    Relay,
    /// A latch an attacker made: stops lifted, forged releases.
    ForgedRelay,
    /// The participant restarts: it knows nothing until a press or a relay.
    Restart,
}

fn heard() -> impl Strategy<Value = Heard> {
    prop_oneof![
        4 => Just(Heard::Press),
        2 => (0usize..8).prop_map(Heard::OldPress),
        3 => (0usize..3).prop_map(|lag| Heard::Release { lag }),
        1 => Just(Heard::Forged),
        1 => Just(Heard::Unknown),
        2 => (0usize..8).prop_map(Heard::Replay),
        2 => Just(Heard::Relay),
        1 => Just(Heard::ForgedRelay),
        1 => Just(Heard::Restart),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]
    /// Over random sequences of presses, releases (signed, forged, unknown,
    /// replayed, stale), relays (true and forged), lost messages and
    /// restarts, with a cap small enough to be passed: a press is never
    /// ignored unless a verified release lifted that very press; whenever
    /// the participant goes from stopped to free, a release the operator
    /// signed after every press it had heard did it; a restarted
    /// participant knows nothing (held) until a press or a latch teaches it.
    #[test]
    fn no_sequence_ignores_a_press_or_lifts_one_made_after_the_release(steps in proptest::collection::vec((heard(), any::<bool>()), 1..120)) {
        let keys = keys();
        let mut me: Option<StopBook> = Some(StopBook::with_cap(3));
        // Another participant that hears the same traffic, but loses some of it.
        let mut peer = StopBook::with_cap(3);
        let mut pressed_at: std::collections::BTreeMap<StopId, usize> = Default::default();
        let mut pressed: Vec<StopId> = Vec::new();
        // Each release with the step whose stops the operator looked at.
        let mut releases: Vec<(StopRelease, usize)> = Vec::new();
        // What the operator would see at each step (the two latches' stops).
        let mut snapshots: Vec<Vec<StopId>> = Vec::new();
        // The presses `me` heard since it was last free.
        let mut heard_since_free: Vec<StopId> = Vec::new();
        let mut nonce = 0;
        for (k, (step, lost_by_peer)) in steps.into_iter().enumerate() {
            let mut seen: Vec<StopId> = peer.latch().in_force.clone();
            if let Some(b) = &me { seen.extend(b.latch().in_force.iter().copied()); }
            seen.sort_unstable();
            seen.dedup();
            snapshots.push(seen);
            let was_engaged = me.as_ref().map(StopBook::engaged);
            // The releases that could lift `me` this step.
            let mut candidates: Vec<usize> = Vec::new();
            match step.clone() {
                Heard::Press => {
                    let id = StopId(pressed.len() as u64 + 1);
                    pressed.push(id);
                    pressed_at.insert(id, k);
                    learn_stop(&mut me, StopHeard::Press(id), &keys);
                    prop_assert!(me.as_ref().is_some_and(StopBook::engaged), "a new press engages");
                    heard_since_free.push(id);
                    if !lost_by_peer { let _ = peer.press(id); }
                }
                Heard::OldPress(i) if !pressed.is_empty() => {
                    let id = pressed[i % pressed.len()];
                    let (_, refused) = learn_stop(&mut me, StopHeard::Press(id), &keys);
                    match refused {
                        None => { prop_assert!(me.as_ref().is_some_and(StopBook::engaged)); heard_since_free.push(id); }
                        Some(StopIgnored::AlreadyLifted(x)) => {
                            let p = pressed_at[&x];
                            prop_assert!(releases.iter().any(|(_, looked)| *looked > p), "press step {} refused, but no operator looked after it", p);
                        }
                        Some(e) => prop_assert!(false, "unexpected {}", e),
                    }
                }
                Heard::OldPress(_) => {}
                Heard::Release { lag } => {
                    let looked = k.saturating_sub(lag);
                    let names = snapshots[looked].clone();
                    nonce += 1;
                    let r = StopRelease::sign(BANK, names, nonce, 1.0, "alice", &operator());
                    releases.push((r.clone(), looked));
                    candidates.push(releases.len() - 1);
                    learn_stop(&mut me, StopHeard::Release(&r), &keys);
                    if !lost_by_peer { let _ = peer.release(&r, &keys); }
                }
                Heard::Forged => {
                    nonce += 1;
                    let mut r = StopRelease::sign(BANK, snapshots[snapshots.len() - 1].clone(), nonce, 1.0, "alice", &operator());
                    r.signature[5] ^= 0x10;
                    let (_, refused) = learn_stop(&mut me, StopHeard::Release(&r), &keys);
                    prop_assert_eq!(refused, Some(StopIgnored::BadSignature));
                }
                Heard::Unknown => {
                    nonce += 1;
                    let r = StopRelease::sign(BANK, snapshots[snapshots.len() - 1].clone(), nonce, 1.0, "mallory", &OperatorSecret::from_seed([3; 32]));
                    let (_, refused) = learn_stop(&mut me, StopHeard::Release(&r), &keys);
                    prop_assert_eq!(refused, Some(StopIgnored::UnknownOperator));
                }
                Heard::Replay(i) if !releases.is_empty() => {
                    let i = i % releases.len();
                    candidates.push(i);
                    let r = releases[i].0.clone();
                    learn_stop(&mut me, StopHeard::Release(&r), &keys);
                }
                Heard::Replay(_) => {}
                Heard::Relay => {
                    // Heartbeats go both ways (unless this one is lost).
                    if let (false, Some(b)) = (lost_by_peer, &me) {
                        let _ = peer.relayed(b.latch(), &keys);
                    }
                    for r in &peer.latch().releases {
                        if let Some(i) = releases.iter().position(|(x, _)| x.nonce == r.nonce) { candidates.push(i); }
                    }
                    learn_stop(&mut me, StopHeard::Relayed(peer.latch()), &keys);
                    // The relayed presses now in force here (a lifted one is skipped).
                    if let Some(b) = &me {
                        heard_since_free.extend(peer.latch().in_force.iter().filter(|id| b.latch().in_force.contains(id)).copied());
                    }
                }
                Heard::ForgedRelay => {
                    let mut forged = StopRelease::sign(BANK, pressed.clone(), 9_999, 1.0, "alice", &operator());
                    forged.lifts.push(StopId(12_345));
                    let latch = StopLatch { in_force: vec![], releases: vec![forged] };
                    learn_stop(&mut me, StopHeard::Relayed(&latch), &keys);
                }
                Heard::Restart => {
                    me = None;
                    heard_since_free.clear();
                }
            }
            let now_engaged = me.as_ref().map(StopBook::engaged);
            if was_engaged == Some(true) && now_engaged == Some(false) {
                // Lifted: by a release whose operator looked after every press it had heard.
                let newest_press = heard_since_free.iter().filter_map(|id| pressed_at.get(id)).max().copied();
                let ok = candidates.iter().any(|&i| newest_press.is_none_or(|p| releases[i].1 > p));
                prop_assert!(ok, "step {}: free, but no operator looked after press step {:?}: {:?}", k, newest_press,
                    candidates.iter().map(|&i| releases[i].1).collect::<Vec<_>>());
            }
            if now_engaged == Some(false) { heard_since_free.clear(); }
            if matches!(step, Heard::Restart) { prop_assert!(me.is_none(), "a restarted participant is held"); }
        }
    }
}
