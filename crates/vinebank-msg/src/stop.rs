//! The emergency stop: presses that anyone may send, releases that only an
//! operator can sign, and the latch every participant keeps.
//!
//! The rules (the same in the agents, the coordinator, the gateway's
//! receivers and the operator's tool; `docs/guide/safety.md` says who sends
//! what on which path):
//! * a press ([`EmergencyStop`]) names itself with a [`StopId`] and is always
//!   obeyed, whoever sends it, on whichever path, whatever its time;
//! * a release ([`StopRelease`]) counts only if an operator key of the bank
//!   signed it, it names every stop in force where it arrives, and its nonce
//!   was not seen before; a stop it lifted stays lifted (a late copy of that
//!   press does not re-engage: a new press is a new id);
//! * a latch passed on by another participant ([`StopLatch`] in heartbeats
//!   and assignments) can only engage; the operators' releases it carries
//!   are the operators' own bytes, each checked as if heard directly.
//!
//! No clock orders anything here: ids and signatures do.

use ed25519_dalek::{Signature, Signer, SigningKey, Verifier, VerifyingKey};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};

/// One press of an emergency stop, named by whoever pressed it (a random
/// number: a new press is a new id).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct StopId(pub u64);

impl StopId {
    /// The id that stands for the presses past [`MAX_STOPS_IN_FORCE`]
    /// after `absorbed` joined them (`previous`: the one that stood for
    /// them before): a new one with every press absorbed, so a release
    /// signed before a press never names the id that covers it. Its top
    /// bit is set (the operator's tool presses with ids whose top bit is
    /// clear).
    #[must_use]
    pub fn overflow(previous: Option<Self>, absorbed: Self) -> Self {
        // splitmix64 of the pair: any change of either changes the id.
        let mut z = previous.map_or(0x9e37_79b9_7f4a_7c15, |p| p.0) ^ absorbed.0.rotate_left(17);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        Self((z ^ (z >> 31)) | 1 << 63)
    }
}

impl std::fmt::Display for StopId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// Stop every arm: one press. Anyone may send it; it is always obeyed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmergencyStop {
    /// This press.
    pub id: StopId,
    /// Why, for the logs.
    pub reason: String,
    /// When it was pressed, s since the Unix epoch (the presser's clock):
    /// for the audit log only, it orders nothing.
    pub issued_s: f64,
}

/// An operator's release of the stops it names, signed with the
/// operator's Ed25519 key over the bank's name and every other field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopRelease {
    /// The stops it lifts, sorted: it counts only where these are all the
    /// stops in force.
    pub lifts: Vec<StopId>,
    /// Chosen at random per release: a release heard twice counts once.
    pub nonce: u64,
    /// When it was signed, s since the Unix epoch (the operator's clock):
    /// for the audit log only.
    pub issued_s: f64,
    /// The operator key's name in the bank config (`[[operators]] name`).
    pub operator: String,
    /// The Ed25519 signature (64 bytes) of [`StopRelease::signed_bytes`].
    pub signature: Vec<u8>,
}

impl StopRelease {
    /// Signs a release of `lifts` for `bank` with an operator's key.
    #[must_use]
    pub fn sign(bank: &str, mut lifts: Vec<StopId>, nonce: u64, issued_s: f64, operator: &str, key: &OperatorSecret) -> Self {
        lifts.sort_unstable();
        lifts.dedup();
        let mut r = Self { lifts, nonce, issued_s, operator: operator.to_owned(), signature: Vec::new() };
        r.signature = key.0.sign(&r.signed_bytes(bank)).to_bytes().to_vec();
        r
    }

    /// What the signature covers: a domain tag, the bank's name (a release
    /// for one bank lifts nothing on another) and every field but the
    /// signature.
    #[must_use]
    pub fn signed_bytes(&self, bank: &str) -> Vec<u8> {
        let mut out = b"vinebank stop release v1\0".to_vec();
        let fields = (bank, &self.lifts, self.nonce, self.issued_s, &self.operator);
        // Encoding plain values into a Vec cannot fail.
        out.extend(postcard::to_allocvec(&fields).unwrap_or_default());
        out
    }
}

/// An operator's signing key (the 32-byte Ed25519 seed).
pub struct OperatorSecret(SigningKey);

impl OperatorSecret {
    /// The key from its 32-byte seed.
    #[must_use]
    pub fn from_seed(seed: [u8; 32]) -> Self {
        Self(SigningKey::from_bytes(&seed))
    }

    /// The key from its seed written as 64 hex digits (a key file's text,
    /// surrounding white space ignored).
    ///
    /// # Errors
    /// If the text is not 64 hex digits.
    pub fn from_hex(text: &str) -> Result<Self, KeyError> {
        Ok(Self::from_seed(hex32(text)?))
    }

    /// The seed as 64 hex digits (what a key file holds).
    #[must_use]
    pub fn to_hex(&self) -> String {
        to_hex(&self.0.to_bytes())
    }

    /// The public key as 64 hex digits (what the bank config holds).
    #[must_use]
    pub fn public_hex(&self) -> String {
        to_hex(self.0.verifying_key().as_bytes())
    }
}

impl std::fmt::Debug for OperatorSecret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "OperatorSecret(public {})", self.public_hex())
    }
}

/// Why a key did not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    /// Not 64 hex digits.
    #[error("not a key: expected 64 hex digits, found {found} characters")]
    NotHex {
        /// How many characters there were.
        found: usize,
    },
    /// 32 bytes that are not an Ed25519 public key.
    #[error("not an Ed25519 public key")]
    NotAPoint,
    /// Two keys of one name.
    #[error("operator {0:?} is named twice")]
    Duplicate(String),
}

/// The operators' public keys of one bank: who may release its stops.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OperatorKeys {
    bank: String,
    keys: BTreeMap<String, VerifyingKey>,
}

impl OperatorKeys {
    /// No operator: no release can lift a stop of `bank` (only restarting
    /// every participant clears it).
    #[must_use]
    pub fn none(bank: &str) -> Self {
        Self { bank: bank.to_owned(), keys: BTreeMap::new() }
    }

    /// The keys of `bank`, each `(name, public key as 64 hex digits)`.
    ///
    /// # Errors
    /// The first key that does not parse (with its index), or a name given twice.
    pub fn new<'a>(bank: &str, keys: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<Self, (usize, KeyError)> {
        let mut out = Self::none(bank);
        for (i, (name, public_hex)) in keys.into_iter().enumerate() {
            let key = VerifyingKey::from_bytes(&hex32(public_hex).map_err(|e| (i, e))?).map_err(|_| (i, KeyError::NotAPoint))?;
            if out.keys.insert(name.to_owned(), key).is_some() {
                return Err((i, KeyError::Duplicate(name.to_owned())));
            }
        }
        Ok(out)
    }

    /// The name of the operator whose public key is `public_hex` (64 hex digits).
    #[must_use]
    pub fn name_of(&self, public_hex: &str) -> Option<&str> {
        let key = hex32(public_hex).ok()?;
        self.keys.iter().find(|(_, k)| k.as_bytes() == &key).map(|(n, _)| n.as_str())
    }

    /// The same keys for the bank renamed `bank` (a generated bank takes a
    /// name of its own: releases are signed for that name).
    #[must_use]
    pub fn renamed(&self, bank: &str) -> Self {
        Self { bank: bank.to_owned(), keys: self.keys.clone() }
    }

    /// The bank these keys release stops of.
    #[must_use]
    pub fn bank(&self) -> &str {
        &self.bank
    }

    /// How many operators there are.
    #[must_use]
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// Whether there is none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// Whether one of these operators signed `release` for this bank.
    ///
    /// # Errors
    /// Why not: an operator the bank does not know, or a signature that
    /// does not verify (forged, altered, or signed for another bank).
    pub fn verify(&self, release: &StopRelease) -> Result<(), StopIgnored> {
        let key = self.keys.get(&release.operator).ok_or(StopIgnored::UnknownOperator)?;
        let sig = Signature::from_slice(&release.signature).map_err(|_| StopIgnored::BadSignature)?;
        key.verify(&release.signed_bytes(&self.bank), &sig).map_err(|_| StopIgnored::BadSignature)
    }
}

/// The most stops a latch names at once; presses past it are stood for
/// by one more id ([`StopId::overflow`]), new with each press absorbed.
pub const MAX_STOPS_IN_FORCE: usize = 64;
/// How many verified releases a latch passes on (the newest), so a
/// participant that missed some learns them.
pub const RELEASES_PASSED_ON: usize = 4;
/// How many lifted stop ids, and seen release nonces, a participant
/// remembers (a copy of a press older than that, heard again, engages).
pub const LIFTED_REMEMBERED: usize = 1024;

/// The stop as one participant passes it on (in heartbeats, assignments
/// and status reports): the stops in force and the newest releases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StopLatch {
    /// The stops in force, sorted (empty: none).
    pub in_force: Vec<StopId>,
    /// The newest verified releases this participant took, oldest first,
    /// as the operators signed them.
    pub releases: Vec<StopRelease>,
}

impl StopLatch {
    /// No stop in force, none ever released.
    pub const NEVER: Self = Self { in_force: Vec::new(), releases: Vec::new() };

    /// Whether a stop is in force.
    #[must_use]
    pub fn engaged(&self) -> bool {
        !self.in_force.is_empty()
    }

    /// The latch of one press, with nothing released.
    #[must_use]
    pub fn of(id: StopId) -> Self {
        Self { in_force: vec![id], releases: Vec::new() }
    }
}

/// Why a stop command heard changed nothing. Counted, and logged once,
/// unless it is a repeat ([`StopIgnored::is_repeat`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StopIgnored {
    /// Heard on a key it does not belong on (a release on the engage key,
    /// where every credential may publish), or not a stop command at all.
    #[error("not a stop on the stop's key (a release there is refused)")]
    OffItsKey,
    /// A release signed by no operator of this bank.
    #[error("a release by an operator this bank does not know")]
    UnknownOperator,
    /// A release whose signature does not verify.
    #[error("a release whose signature does not verify")]
    BadSignature,
    /// A release heard before (its nonce).
    #[error("a release heard before (replayed)")]
    Replayed,
    /// A release that does not name this stop, in force here.
    #[error("a release that does not name stop {0}, in force here")]
    LeavesStopInForce(StopId),
    /// A press that a verified release already lifted.
    #[error("a press of stop {0}, which a release lifted")]
    AlreadyLifted(StopId),
}

impl StopIgnored {
    /// A command heard again that was already taken: a release's nonce
    /// seen, a press already lifted. The operator's tool repeats both
    /// until every arm confirms, so these are not counted; they change
    /// nothing either way (a replay cannot lift a newer press).
    #[must_use]
    pub fn is_repeat(self) -> bool {
        matches!(self, Self::Replayed | Self::AlreadyLifted(_))
    }
}

/// What one participant knows of the stop: the latch it passes on, and
/// the stops lifted and releases seen that it remembers.
#[derive(Debug, Clone, PartialEq)]
pub struct StopBook {
    latch: StopLatch,
    /// How many presses the latch names before it stands for the rest
    /// with one overflow id ([`MAX_STOPS_IN_FORCE`]; smaller in tests).
    cap: usize,
    /// The id standing for the presses past the cap, if any (in `latch`).
    overflow: Option<StopId>,
    /// The presses it stands for (a repeat of one changes nothing).
    absorbed: VecDeque<StopId>,
    lifted: VecDeque<StopId>,
    nonces: VecDeque<u64>,
    /// Nonces of verified releases refused here (a stop in force they do
    /// not name): passed on again, they are not counted again.
    refused: VecDeque<u64>,
}

/// What a stop command did to a [`StopBook`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopChange {
    /// Nothing changed (a press already in force, a release relayed again).
    None,
    /// A stop came into force (or one more did).
    Engaged,
    /// A release lifted every stop in force.
    Released,
}

impl Default for StopBook {
    fn default() -> Self {
        Self::with_cap(MAX_STOPS_IN_FORCE)
    }
}

impl StopBook {
    /// A participant that has heard of no stop.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// As [`StopBook::new`], naming at most `cap` presses before the
    /// overflow id stands for the rest (tests reach the cap with this).
    #[must_use]
    pub fn with_cap(cap: usize) -> Self {
        Self {
            latch: StopLatch::NEVER,
            cap: cap.max(1),
            overflow: None,
            absorbed: VecDeque::new(),
            lifted: VecDeque::new(),
            nonces: VecDeque::new(),
            refused: VecDeque::new(),
        }
    }

    /// The latch to pass on.
    #[must_use]
    pub fn latch(&self) -> &StopLatch {
        &self.latch
    }

    /// Whether a stop is in force.
    #[must_use]
    pub fn engaged(&self) -> bool {
        self.latch.engaged()
    }

    /// Takes a press, from whoever and whenever. It engages unless a
    /// verified release lifted that very press.
    ///
    /// # Errors
    /// [`StopIgnored::AlreadyLifted`].
    pub fn press(&mut self, id: StopId) -> Result<StopChange, StopIgnored> {
        if self.lifted.contains(&id) {
            return Err(StopIgnored::AlreadyLifted(id));
        }
        if self.latch.in_force.contains(&id) || self.absorbed.contains(&id) {
            return Ok(StopChange::None);
        }
        let was = self.engaged();
        if self.latch.in_force.len() - usize::from(self.overflow.is_some()) >= self.cap {
            // Past the cap: a new overflow id stands for this press and the
            // ones before it (a release signed before now names the old one).
            remember(&mut self.absorbed, id);
            let next = StopId::overflow(self.overflow, id);
            self.latch.in_force.retain(|i| Some(*i) != self.overflow);
            self.overflow = Some(next);
            self.latch.in_force.push(next);
        } else {
            self.latch.in_force.push(id);
        }
        self.latch.in_force.sort_unstable();
        Ok(if was { StopChange::None } else { StopChange::Engaged })
    }

    /// Takes an operator's release, heard on its key or passed on.
    ///
    /// # Errors
    /// Why it lifted nothing: unsigned or forged, replayed, or a stop in
    /// force here that it does not name (pressed after the operator looked).
    pub fn release(&mut self, r: &StopRelease, keys: &OperatorKeys) -> Result<StopChange, StopIgnored> {
        keys.verify(r)?;
        if self.nonces.contains(&r.nonce) {
            return Err(StopIgnored::Replayed);
        }
        if let Some(&left) = self.latch.in_force.iter().find(|id| !r.lifts.contains(id)) {
            if !self.refused.contains(&r.nonce) {
                remember(&mut self.refused, r.nonce);
            }
            return Err(StopIgnored::LeavesStopInForce(left));
        }
        remember(&mut self.nonces, r.nonce);
        // The presses lifted: those it names (not an overflow id, which
        // stands for others and is never pressed again) and those an
        // overflow id here stood for.
        let named = r.lifts.iter().copied().filter(|id| Some(*id) != self.overflow);
        for id in named.chain(std::mem::take(&mut self.absorbed)) {
            if !self.lifted.contains(&id) {
                remember(&mut self.lifted, id);
            }
        }
        self.overflow = None;
        let was = self.engaged();
        self.latch.in_force.clear();
        self.latch.releases.push(r.clone());
        if self.latch.releases.len() > RELEASES_PASSED_ON {
            self.latch.releases.remove(0);
        }
        Ok(if was { StopChange::Released } else { StopChange::None })
    }

    /// Takes any stop command: the one dispatch every participant uses.
    /// Returns what changed and the refusal, if any (to count unless
    /// [`StopIgnored::is_repeat`]).
    pub fn hear(&mut self, heard: StopHeard<'_>, keys: &OperatorKeys) -> (StopChange, Option<StopIgnored>) {
        let done = |r: Result<StopChange, StopIgnored>| match r {
            Ok(c) => (c, None),
            Err(why) => (StopChange::None, Some(why)),
        };
        match heard {
            StopHeard::Press(id) => done(self.press(id)),
            StopHeard::Release(r) => done(self.release(r, keys)),
            StopHeard::Relayed(l) => self.relayed(l, keys),
        }
    }

    /// Takes a latch another participant passed on: its releases first
    /// (each checked as if heard directly; one already taken is skipped
    /// quietly), then its stops in force (each a press; one lifted here
    /// is skipped quietly: it is the sender's old state). It can engage,
    /// and the operators' own releases it carries can lift; the sender's
    /// word alone never lifts a stop.
    ///
    /// Returns what changed overall, and the first refusal among the
    /// releases it carried (to count; one refused before is not again).
    pub fn relayed(&mut self, heard: &StopLatch, keys: &OperatorKeys) -> (StopChange, Option<StopIgnored>) {
        let was = self.engaged();
        let mut refused = None;
        // No more than a latch passes on: a flood of forged ones costs
        // at most this many checks per message.
        for r in heard.releases.iter().rev().take(RELEASES_PASSED_ON).rev() {
            if self.nonces.contains(&r.nonce) || self.refused.contains(&r.nonce) {
                continue;
            }
            if let Err(why) = self.release(r, keys) {
                refused.get_or_insert(why);
            }
        }
        for &id in &heard.in_force {
            let _ = self.press(id);
        }
        let change = match (was, self.engaged()) {
            (false, true) => StopChange::Engaged,
            (true, false) => StopChange::Released,
            _ => StopChange::None,
        };
        (change, refused)
    }
}

/// A stop command as a participant hears it.
#[derive(Debug, Clone, Copy)]
pub enum StopHeard<'a> {
    /// A press, on the engage key (or a runner's stop tap).
    Press(StopId),
    /// An operator's release, on the release key.
    Release(&'a StopRelease),
    /// Another participant's latch (a heartbeat, an assignment).
    Relayed(&'a StopLatch),
}

/// What a participant that may know nothing yet (`known` `None`: it has
/// just started, and holds) learns from `heard`; the one rule the agents
/// apply. A press or a relayed latch teaches it the stop; a release does
/// not (verified or not, it cannot say whether another stop is in force),
/// so it stays unknowing and held. Returns what changed and the refusal,
/// if any (to count unless [`StopIgnored::is_repeat`]).
pub fn learn_stop(known: &mut Option<StopBook>, heard: StopHeard<'_>, keys: &OperatorKeys) -> (StopChange, Option<StopIgnored>) {
    if let Some(book) = known.as_mut() {
        return book.hear(heard, keys);
    }
    if let StopHeard::Release(r) = heard {
        return (StopChange::None, keys.verify(r).err());
    }
    known.get_or_insert_with(StopBook::new).hear(heard, keys)
}

fn remember<T: PartialEq>(q: &mut VecDeque<T>, v: T) {
    if q.len() >= LIFTED_REMEMBERED {
        q.pop_front();
    }
    q.push_back(v);
}

fn hex32(text: &str) -> Result<[u8; 32], KeyError> {
    let t = text.trim();
    let bad = KeyError::NotHex { found: t.chars().count() };
    if t.len() != 64 || !t.is_ascii() {
        return Err(bad);
    }
    let mut out = [0u8; 32];
    for (i, b) in out.iter_mut().enumerate() {
        *b = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).map_err(|_| bad.clone())?;
    }
    Ok(out)
}

fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests;
