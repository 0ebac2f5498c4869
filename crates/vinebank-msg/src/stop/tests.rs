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
fn presses_past_the_cap_are_kept_as_more_which_a_release_must_name() {
    let keys = keys();
    let ids: Vec<u64> = (1..=MAX_STOPS_IN_FORCE as u64 + 5).collect();
    let mut b = stopped(&ids);
    assert_eq!(b.latch().in_force.len(), MAX_STOPS_IN_FORCE + 1);
    assert!(b.latch().in_force.contains(&StopId::MORE));
    let named: Vec<u64> = (1..=MAX_STOPS_IN_FORCE as u64).collect();
    assert_eq!(b.release(&release(&named, 1), &keys), Err(StopIgnored::LeavesStopInForce(StopId::MORE)));
    let mut all = named;
    all.push(u64::MAX);
    assert_eq!(b.release(&release(&all, 2), &keys), Ok(StopChange::Released));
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
    /// The operator's release of the stops in force at the operator's view
    /// (which may lag: `lag` presses behind).
    Release { lag: usize },
    /// A release with a bad signature, naming everything ever pressed.
    Forged,
    /// A release by a key the bank does not know.
    Unknown,
    /// An earlier verified release again.
    Replay(usize),
    /// Another participant's latch (which heard only some of the traffic).
    Relay,
    /// The participant restarts: it knows nothing, and learns from a relay.
    Restart,
}

fn heard() -> impl Strategy<Value = Heard> {
    prop_oneof![
        3 => Just(Heard::Press),
        2 => (0usize..8).prop_map(Heard::OldPress),
        3 => (0usize..3).prop_map(|lag| Heard::Release { lag }),
        1 => Just(Heard::Forged),
        1 => Just(Heard::Unknown),
        2 => (0usize..8).prop_map(Heard::Replay),
        2 => Just(Heard::Relay),
        1 => Just(Heard::Restart),
    ]
}

proptest! {
    /// Over random sequences of presses, releases (signed, forged, unknown,
    /// replayed, stale), relays, lost messages and restarts: an engage is
    /// never ignored unless a verified release lifted that very press; a
    /// stop is lifted only by a verified release naming every stop in
    /// force; a restarted participant is held until it learns the latch.
    #[test]
    fn no_sequence_ignores_a_press_or_lifts_a_stop_without_the_operator(steps in proptest::collection::vec((heard(), any::<bool>()), 1..60)) {
        let keys = keys();
        let mut me: Option<StopBook> = Some(StopBook::new());
        // Another participant that hears the same traffic, but loses some of it.
        let mut peer = StopBook::new();
        let mut pressed: Vec<StopId> = Vec::new();
        let mut releases: Vec<StopRelease> = Vec::new();
        let mut nonce = 0;
        for (step, lost_by_peer) in steps {
            let before = me.as_ref().map(|b| b.latch().in_force.clone());
            let step_was = step.clone();
            let mut verified_release: Option<StopRelease> = None;
            match step {
                Heard::Press => {
                    let id = StopId(pressed.len() as u64 + 1);
                    pressed.push(id);
                    let b = me.get_or_insert_with(StopBook::new);
                    prop_assert!(b.press(id).is_ok());
                    prop_assert!(b.engaged(), "a new press engages");
                    if !lost_by_peer { let _ = peer.press(id); }
                }
                Heard::OldPress(i) if !pressed.is_empty() => {
                    let id = pressed[i % pressed.len()];
                    if let Some(b) = me.as_mut() {
                        match b.press(id) {
                            Ok(_) => prop_assert!(b.engaged()),
                            Err(StopIgnored::AlreadyLifted(x)) => prop_assert!(releases.iter().any(|r| r.lifts.contains(&x)), "refused only if an operator lifted it"),
                            Err(e) => prop_assert!(false, "unexpected {e}"),
                        }
                    }
                }
                Heard::OldPress(_) => {}
                Heard::Release { lag } => {
                    let seen = pressed.len().saturating_sub(lag);
                    let names: Vec<StopId> = pressed[..seen].to_vec();
                    nonce += 1;
                    let r = StopRelease::sign(BANK, names, nonce, 1.0, "alice", &operator());
                    if let Some(b) = me.as_mut() && b.release(&r, &keys).is_ok() {
                        verified_release = Some(r.clone());
                    }
                    if !lost_by_peer { let _ = peer.release(&r, &keys); }
                    releases.push(r);
                }
                Heard::Forged => {
                    nonce += 1;
                    let mut r = StopRelease::sign(BANK, pressed.clone(), nonce, 1.0, "alice", &operator());
                    r.signature[5] ^= 0x10;
                    if let Some(b) = me.as_mut() { prop_assert_eq!(b.release(&r, &keys), Err(StopIgnored::BadSignature)); }
                }
                Heard::Unknown => {
                    nonce += 1;
                    let r = StopRelease::sign(BANK, pressed.clone(), nonce, 1.0, "mallory", &OperatorSecret::from_seed([3; 32]));
                    if let Some(b) = me.as_mut() { prop_assert_eq!(b.release(&r, &keys), Err(StopIgnored::UnknownOperator)); }
                }
                Heard::Replay(i) if !releases.is_empty() => {
                    let r = releases[i % releases.len()].clone();
                    if let Some(b) = me.as_mut() && b.release(&r, &keys).is_ok() {
                        verified_release = Some(r);
                    }
                }
                Heard::Replay(_) => {}
                Heard::Relay => {
                    let b = me.get_or_insert_with(StopBook::new);
                    // Heartbeats go both ways (unless this one is lost).
                    if !lost_by_peer {
                        let _ = peer.relayed(b.latch(), &keys);
                    }
                    let (_, _) = b.relayed(peer.latch(), &keys);
                    // Whatever it lifted, a release the operator signed and
                    // the peer passed on did.
                    if before.as_ref().is_some_and(|f| !f.is_empty()) && !b.engaged() {
                        let f = before.clone().unwrap_or_default();
                        let carried = peer.latch().releases.iter().any(|r| f.iter().all(|id| r.lifts.contains(id)));
                        prop_assert!(carried, "a relay lifted {:?} with no signed release naming them", f);
                    }
                }
                Heard::Restart => {
                    // It knows nothing (held) until it learns the latch from a relay.
                    let mut b = StopBook::new();
                    let _ = b.relayed(peer.latch(), &keys);
                    prop_assert_eq!(b.engaged(), peer.engaged(), "a restarted participant learns the peer's stop");
                    me = Some(b);
                }
            }
            if let Some(r) = &verified_release {
                // A release lifted the stops: it named every one in force.
                let f = before.clone().unwrap_or_default();
                prop_assert!(f.iter().all(|id| r.lifts.contains(id)));
            }
            let restarted = matches!(step_was, Heard::Restart);
            if let (Some(f), Some(b)) = (&before, &me)
                && !restarted
                && !f.is_empty()
                && !b.engaged()
            {
                let signed_one_naming_all = releases.iter().any(|r| f.iter().all(|id| r.lifts.contains(id)));
                prop_assert!(signed_one_naming_all, "stops {:?} lifted without a signed release naming them all", f);
            }
        }
    }
}
