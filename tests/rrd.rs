//! Reads a Rerun recording back through Rerun's own decoder and chunk
//! types (not by looking at the file size): which entities it holds, with
//! which archetypes and components, on which time lines, and the values of
//! a few components the tests check.

use re_chunk::Chunk;
use re_log_types::LogMsg;
use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

/// What the recording holds for one entity.
#[derive(Debug, Default, Clone)]
pub struct Entity {
    /// Archetype short names (`Points3D`, ...), static or not.
    pub archetypes: BTreeSet<String>,
    /// Component identifiers (`Points3D:positions`, ...).
    pub components: BTreeSet<String>,
    /// Rows over all its chunks.
    pub rows: usize,
    /// Time lines its temporal chunks are on.
    pub timelines: BTreeSet<String>,
}

/// A decoded recording (the data store only; blueprint entities are apart).
#[derive(Debug)]
pub struct Recording {
    /// Entity path (without the leading `/`) -> what it holds.
    pub entities: BTreeMap<String, Entity>,
    /// Every data chunk, in file order.
    pub chunks: Vec<Chunk>,
    /// Blueprint chunks seen.
    pub blueprint_chunks: usize,
    /// Blueprint entity path (without the leading `/`) -> component identifiers.
    pub blueprint_entities: BTreeMap<String, BTreeSet<String>>,
    /// The decoder's error at the end, if the file stops inside a message
    /// (what a killed writer leaves); everything before it was decoded.
    pub tail_error: Option<String>,
}

/// Loads `path`. Decoding stops at the first error, which is returned in
/// `tail_error` (a complete file has none).
///
/// # Panics
/// If the file cannot be opened or its first message does not decode.
#[must_use]
pub fn load(path: &Path) -> Recording {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    let mut rec = Recording {
        entities: BTreeMap::new(),
        chunks: Vec::new(),
        blueprint_chunks: 0,
        blueprint_entities: BTreeMap::new(),
        tail_error: None,
    };
    for (i, msg) in re_log_encoding::DecoderApp::decode_lazy(BufReader::new(file)).enumerate() {
        let msg = match msg {
            Ok(m) => m,
            Err(e) => {
                assert!(i > 0, "{} does not decode at all: {e}", path.display());
                rec.tail_error = Some(e.to_string());
                break;
            }
        };
        let LogMsg::ArrowMsg(store, arrow) = msg else { continue };
        let chunk = Chunk::from_arrow_msg(&arrow).unwrap_or_else(|e| panic!("a chunk of {} does not load: {e}", path.display()));
        if store.kind() == re_log_types::StoreKind::Blueprint {
            rec.blueprint_chunks += 1;
            let name = chunk.entity_path().to_string().trim_start_matches('/').to_owned();
            let e = rec.blueprint_entities.entry(name).or_default();
            e.extend(chunk.component_descriptors().map(|d| d.component.to_string()));
            continue;
        }
        let name = chunk.entity_path().to_string().trim_start_matches('/').to_owned();
        let e = rec.entities.entry(name).or_default();
        for d in chunk.component_descriptors() {
            if let Some(a) = d.archetype {
                e.archetypes.insert(a.short_name().to_owned());
            }
            e.components.insert(d.component.to_string());
        }
        e.rows += chunk.num_rows();
        for t in chunk.timelines().keys() {
            e.timelines.insert(t.to_string());
        }
        rec.chunks.push(chunk);
    }
    rec
}

impl Recording {
    /// The entity at `path` (no leading `/`).
    ///
    /// # Panics
    /// If the recording has no such entity.
    #[must_use]
    pub fn entity(&self, path: &str) -> &Entity {
        self.entities
            .get(path)
            .unwrap_or_else(|| panic!("no entity {path}; the recording has {:?}", self.entities.keys().collect::<Vec<_>>()))
    }

    /// Asserts that `path` holds `archetype` (and panics naming what it holds otherwise).
    pub fn expect(&self, path: &str, archetype: &str) {
        let e = self.entity(path);
        assert!(e.archetypes.contains(archetype), "{path} holds {:?}, not {archetype}", e.archetypes);
    }

    /// The class ids of the latest `Points3D:class_ids` row of `path` on `timeline`.
    #[must_use]
    pub fn latest_class_ids(&self, path: &str, timeline: &'static str) -> Vec<u16> {
        let component = re_chunk::ComponentIdentifier::from("Points3D:class_ids");
        let mut best: Option<(i64, Vec<u16>)> = None;
        for c in self.chunks.iter().filter(|c| c.entity_path().to_string().trim_start_matches('/') == path) {
            let Some(times) = c.timelines().get(&re_log_types::TimelineName::from(timeline)) else { continue };
            let times: Vec<i64> = times.times_raw().to_vec();
            for (t, ids) in times.iter().zip(c.iter_component::<rerun::components::ClassId>(component)) {
                let ids: Vec<u16> = ids.iter().map(|id| id.0.0).collect();
                if ids.is_empty() {
                    continue;
                }
                if best.as_ref().is_none_or(|(bt, _)| t >= bt) {
                    best = Some((*t, ids));
                }
            }
        }
        best.map(|(_, ids)| ids).unwrap_or_default()
    }

    /// How many strips the latest `LineStrips3D:strips` row of `path` holds.
    #[must_use]
    pub fn latest_strip_count(&self, path: &str) -> usize {
        let component = re_chunk::ComponentIdentifier::from("LineStrips3D:strips");
        self.chunks
            .iter()
            .filter(|c| c.entity_path().to_string().trim_start_matches('/') == path && !c.is_static())
            .flat_map(|c| c.iter_component::<rerun::components::LineStrip3D>(component).map(|s| s.len()).collect::<Vec<_>>())
            .filter(|n| *n > 0)
            .last()
            .unwrap_or(0)
    }

    /// Rows of `path` on `timeline` (temporal rows only).
    #[must_use]
    pub fn rows_on(&self, path: &str, timeline: &'static str) -> usize {
        self.chunks
            .iter()
            .filter(|c| c.entity_path().to_string().trim_start_matches('/') == path)
            .filter(|c| c.timelines().contains_key(&re_log_types::TimelineName::from(timeline)))
            .map(Chunk::num_rows)
            .sum()
    }

    /// The newest time of `path` on `timeline`, seconds (Unix seconds for `time`).
    #[must_use]
    pub fn max_time_s(&self, path: &str, timeline: &'static str) -> Option<f64> {
        self.chunks
            .iter()
            .filter(|c| c.entity_path().to_string().trim_start_matches('/') == path)
            .filter_map(|c| c.timelines().get(&re_log_types::TimelineName::from(timeline)))
            .filter_map(|t| t.times_raw().iter().max().copied())
            .max()
            .map(|ns| ns as f64 * 1e-9)
    }

    /// Distinct times on `timeline` over every temporal chunk (the frames drawn).
    #[must_use]
    pub fn distinct_times(&self, timeline: &'static str) -> usize {
        let name = re_log_types::TimelineName::from(timeline);
        let mut all: BTreeSet<i64> = BTreeSet::new();
        for c in &self.chunks {
            if let Some(t) = c.timelines().get(&name) {
                all.extend(t.times_raw().iter().copied());
            }
        }
        all.len()
    }

    /// Text of every `TextLog` row of `path`.
    #[must_use]
    pub fn texts(&self, path: &str) -> Vec<String> {
        self.strings(path, "TextLog:text")
    }

    /// Every value of the text component `component` of `path` (static or not), in file order.
    fn strings(&self, path: &str, component: &'static str) -> Vec<String> {
        let component = re_chunk::ComponentIdentifier::from(component);
        self.chunks
            .iter()
            .filter(|c| c.entity_path().to_string().trim_start_matches('/') == path)
            .flat_map(|c| {
                c.iter_component::<rerun::components::Text>(component)
                    .flat_map(|t| t.iter().map(|x| x.as_str().to_owned()).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            })
            .collect()
    }
}

/// One time series read back: (time in ns on its time line, value), in time order.
pub type Series = Vec<(i64, f64)>;

impl Recording {
    /// Paths of every entity holding `Scalars` on `timeline`.
    #[must_use]
    pub fn scalar_paths(&self, timeline: &'static str) -> Vec<String> {
        self.entities
            .iter()
            .filter(|(_, e)| e.archetypes.contains("Scalars") && e.timelines.contains(timeline))
            .map(|(p, _)| p.clone())
            .collect()
    }

    /// The first scalar of every `Scalars` row of `path` on `timeline`, in
    /// time order (rows at one time keep their logged order); an empty
    /// row is NaN, a null one (a clear) is left out.
    #[must_use]
    pub fn scalar_series(&self, path: &str, timeline: &'static str) -> Series {
        self.scalar_rows(path, timeline).into_iter().map(|(t, v)| (t, v.first().copied().unwrap_or(f64::NAN))).collect()
    }
}

impl Recording {
    /// Every value of the static component `component` (`SeriesLines:interpolation_mode`, ...) of `path`.
    #[must_use]
    pub fn static_values<C: rerun::Component + Clone>(&self, path: &str, component: &'static str) -> Vec<C> {
        let component = re_chunk::ComponentIdentifier::from(component);
        self.chunks
            .iter()
            .filter(|c| c.is_static() && c.entity_path().to_string().trim_start_matches('/') == path)
            .flat_map(|c| c.iter_component::<C>(component).flat_map(|v| v.to_vec()).collect::<Vec<_>>())
            .collect()
    }

    /// Every `TextDocument:text` value of `path` (static or not), in file order.
    #[must_use]
    pub fn documents(&self, path: &str) -> Vec<String> {
        self.strings(path, "TextDocument:text")
    }
}

impl Recording {
    /// Every `Scalars` row of `path` on `timeline` with all its values, in
    /// time order (rows at one time keep their logged order; null rows, clears, left out).
    #[must_use]
    pub fn scalar_rows(&self, path: &str, timeline: &'static str) -> Vec<(i64, Vec<f64>)> {
        let component = re_chunk::ComponentIdentifier::from("Scalars:scalars");
        let name = re_log_types::TimelineName::from(timeline);
        let mut out = Vec::new();
        for c in self.chunks.iter().filter(|c| c.entity_path().to_string().trim_start_matches('/') == path) {
            if !c.timelines().contains_key(&name) {
                continue;
            }
            let rows = c.iter_component_indices(name, component).zip(c.iter_component::<rerun::components::Scalar>(component));
            for ((t, _), v) in rows {
                out.push((t.as_i64(), v.iter().map(|s| s.0.0).collect()));
            }
        }
        out.sort_by_key(|(t, _)| *t);
        out
    }
}
