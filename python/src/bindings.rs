//! The extension module `granrot._granrot`: one class, `Reader`, over [`Run`], returning
//! numpy arrays that take ownership of the Rust vectors (no copy) and plain dicts, lists
//! and tuples. Every failure is a Python exception (`granrot.RunError`, an `OSError`, with
//! the reader's message; `IndexError` for a frame out of range): nothing here unwraps, so
//! bad bytes cannot panic across the boundary. Reading runs with the GIL released.
//!
//! The user-facing API (`granrot.open`, `Run`, `Frames`, ...) is the Python layer in
//! `granrot/__init__.py`; this module is its engine, described in `_granrot.pyi`.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyIndexError, PyOSError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::Error;
use crate::run::{Column, Run};

pyo3::create_exception!(
    granrot,
    RunError,
    PyOSError,
    "A run file that cannot be opened or read: missing, not MCAP, without granrot metadata, \
     or holding messages that do not decode. The message is the reader's."
);

fn to_py(e: Error) -> PyErr {
    match e {
        Error::Index { .. } => PyIndexError::new_err(e.to_string()),
        _ => RunError::new_err(e.to_string()),
    }
}

/// (N, 3) from xyz interleaved; a length that is not a multiple of 3 is corrupt data.
fn xyz<'py>(py: Python<'py>, flat: Vec<f64>, what: &str) -> PyResult<Bound<'py, PyAny>> {
    let n = flat.len() / 3;
    let a = Array2::from_shape_vec((n, 3), flat)
        .map_err(|_| RunError::new_err(format!("{what}: {n} values do not form xyz triples")))?;
    Ok(a.into_pyarray(py).into_any())
}

fn column<'py>(py: Python<'py>, c: Column) -> Bound<'py, PyAny> {
    match c {
        Column::F64(v) => PyArray1::from_vec(py, v).into_any(),
        Column::U64(v) => PyArray1::from_vec(py, v).into_any(),
    }
}

/// A run opened by the Rust reader of granrot (`schemas::RunChain`): one file, or the pieces
/// of a resumed run.
#[pyclass(frozen, module = "granrot._granrot")]
struct Reader {
    run: Run,
}

#[pymethods]
impl Reader {
    #[new]
    #[pyo3(signature = (paths, alone = false))]
    fn new(py: Python<'_>, paths: Vec<std::path::PathBuf>, alone: bool) -> PyResult<Self> {
        let run = py.detach(|| Run::open_run(&paths, alone)).map_err(to_py)?;
        Ok(Reader { run })
    }

    #[getter]
    fn path(&self) -> String {
        self.run.path().to_string_lossy().into_owned()
    }

    /// The run's files, oldest first (one unless it was resumed).
    #[getter]
    fn pieces(&self) -> Vec<String> {
        self.run
            .pieces()
            .iter()
            .map(|p| p.to_string_lossy().into_owned())
            .collect()
    }

    #[getter]
    fn complete(&self) -> bool {
        self.run.is_complete()
    }

    fn being_written(&self) -> bool {
        self.run.being_written()
    }

    #[getter]
    fn file_size(&self) -> u64 {
        self.run.file_size()
    }

    #[getter]
    fn readable_bytes(&self) -> u64 {
        self.run.readable_bytes()
    }

    /// Corrupt records skipped so far, as dicts of offset, what (which record), reason, lost
    /// (per topic), text.
    fn damage<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for d in self.run.damage() {
            let item = PyDict::new(py);
            item.set_item("offset", d.offset)?;
            item.set_item("what", &d.what)?;
            item.set_item("reason", &d.reason)?;
            item.set_item("lost", d.lost.clone())?;
            item.set_item("message", d.to_string())?;
            out.append(item)?;
        }
        Ok(out)
    }

    /// The `granrot.run` metadata record with typed values; other keys under "extra".
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.run.metadata();
        let d = PyDict::new(py);
        d.set_item("name", &m.name)?;
        d.set_item("n_particles", m.n_particles)?;
        d.set_item("length", m.length)?;
        d.set_item("diameter", m.diameter)?;
        d.set_item("periodic", m.periodic)?;
        d.set_item("omega", m.omega)?;
        d.set_item("dt", m.dt)?;
        d.set_item("big_diameter", m.big_diameter)?;
        d.set_item("seed", m.seed)?;
        d.set_item("steps_per_turn", m.steps_per_turn)?;
        d.set_item("slice_width", m.slice_width)?;
        d.set_item("frame_precision", m.frame_precision)?;
        d.set_item("granrot_version", &m.granrot_version)?;
        d.set_item("extra", m.extra.clone())?;
        Ok(d)
    }

    fn run_toml(&self) -> Option<String> {
        self.run.run_toml().map(str::to_owned)
    }

    fn message_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (topic, n) in self.run.message_counts() {
            d.set_item(topic, n)?;
        }
        Ok(d)
    }

    /// (species uint8, diameters float64) per particle id, or None.
    fn particles<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>> {
        let Some(p) = py.detach(|| self.run.particles()).map_err(to_py)? else {
            return Ok(None);
        };
        let species = p
            .species
            .iter()
            .map(|&s| u8::try_from(s))
            .collect::<std::result::Result<Vec<u8>, _>>()
            .map_err(|_| RunError::new_err("Particles: a species beyond 255"))?;
        Ok(Some((
            PyArray1::from_vec(py, species).into_any(),
            PyArray1::from_vec(py, p.diameters).into_any(),
        )))
    }

    /// The frames the reader can decode: steps, times, turns, counts arrays and "orphaned".
    fn frame_table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let index = py.detach(|| self.run.frame_index()).map_err(to_py)?;
        let e = &index.entries;
        let d = PyDict::new(py);
        d.set_item(
            "steps",
            PyArray1::from_vec(py, e.iter().map(|f| f.step).collect()),
        )?;
        d.set_item(
            "times",
            PyArray1::from_vec(py, e.iter().map(|f| f.time).collect()),
        )?;
        d.set_item(
            "turns",
            PyArray1::from_vec(py, e.iter().map(|f| f.turn).collect()),
        )?;
        d.set_item(
            "counts",
            PyArray1::from_vec(py, e.iter().map(|f| f.count).collect()),
        )?;
        d.set_item("orphaned", index.orphaned)?;
        Ok(d)
    }

    /// Frame i (0 <= i < len): (step, time, turn, positions (N, 3)).
    fn frame<'py>(
        &self,
        py: Python<'py>,
        i: usize,
    ) -> PyResult<(u64, f64, f64, Bound<'py, PyAny>)> {
        let f = py.detach(|| self.run.frame(i)).map_err(to_py)?;
        let flat = f.positions.into_flattened();
        Ok((f.step, f.time, f.turn, xyz(py, flat, "frame")?))
    }

    /// Positions of frames start, start + every, ... below stop: (F, N, 3) float64.
    fn positions<'py>(
        &self,
        py: Python<'py>,
        start: usize,
        stop: usize,
        every: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (flat, chosen, n) = py
            .detach(|| self.run.positions(start, stop, every))
            .map_err(to_py)?;
        let a = Array3::from_shape_vec((chosen.len(), n, 3), flat)
            .map_err(|e| RunError::new_err(format!("positions: {e}")))?;
        Ok(a.into_pyarray(py).into_any())
    }

    /// Slice snapshots: steps, times, turns, centres, y_min, slice_width and the
    /// snapshots x slices arrays small_fraction, small_volume, big_volume.
    fn slices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = py.detach(|| self.run.slices()).map_err(to_py)?;
        let (rows, n) = (t.steps.len(), t.n_slices);
        let d = PyDict::new(py);
        d.set_item("centres", PyArray1::from_vec(py, t.centres()))?;
        d.set_item("y_min", t.y_min)?;
        d.set_item("slice_width", t.slice_width)?;
        for (name, v) in [
            ("small_fraction", t.small_fraction),
            ("small_volume", t.small_volume),
            ("big_volume", t.big_volume),
        ] {
            let a = Array2::from_shape_vec((rows, n), v)
                .map_err(|e| RunError::new_err(format!("slices: {e}")))?;
            d.set_item(name, a.into_pyarray(py))?;
        }
        d.set_item("steps", PyArray1::from_vec(py, t.steps))?;
        d.set_item("times", PyArray1::from_vec(py, t.times))?;
        d.set_item("turns", PyArray1::from_vec(py, t.turns))?;
        Ok(d)
    }

    /// Diagnostics: one 1-D array per field of granrot.v1.Diagnostics, in its order.
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = py.detach(|| self.run.diagnostics()).map_err(to_py)?;
        let d = PyDict::new(py);
        for (name, c) in t {
            d.set_item(name, column(py, c))?;
        }
        Ok(d)
    }

    /// The band tracker of granrot-bands over the slice history: `granrot-bands --json`'s
    /// summary and report, as JSON text.
    #[pyo3(signature = (window, persistence, smoothing, threshold, min_width, samples, drift_window))]
    #[allow(clippy::too_many_arguments)]
    fn bands_json(
        &self,
        py: Python<'_>,
        window: f64,
        persistence: f64,
        smoothing: f64,
        threshold: f64,
        min_width: f64,
        samples: usize,
        drift_window: f64,
    ) -> PyResult<String> {
        let args = tools::cli::TrackerArgs {
            window,
            persistence,
            smoothing,
            threshold,
            min_width,
            samples,
            drift_window,
        };
        py.detach(|| self.run.bands_json(&args)).map_err(to_py)
    }

    /// Checkpoints: dicts of step, time, turn, the (N, 3) state arrays, rng_state,
    /// rebuilds and arithmetic.
    fn checkpoints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let all = py.detach(|| self.run.checkpoints()).map_err(to_py)?;
        let out = PyList::empty(py);
        for c in all {
            let d = PyDict::new(py);
            d.set_item("step", c.step)?;
            d.set_item("time", c.time)?;
            d.set_item("turn", c.turn)?;
            for (name, v) in [
                ("positions", c.positions),
                ("velocities", c.velocities),
                ("angular_velocities", c.angular_velocities),
                ("accelerations", c.accelerations),
                ("angular_accelerations", c.angular_accelerations),
            ] {
                d.set_item(name, xyz(py, v, name)?)?;
            }
            d.set_item("rng_state", PyArray1::from_vec(py, c.rng_state))?;
            d.set_item("rebuilds", c.rebuilds)?;
            d.set_item("arithmetic", c.arithmetic)?;
            out.append(d)?;
        }
        Ok(out)
    }
}

#[pymodule]
fn _granrot(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Reader>()?;
    m.add("RunError", m.py().get_type::<RunError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
