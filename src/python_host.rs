//! pythonfmu FMUs in a process that is not Python.
//!
//! pythonfmu's binary calls libpython (`Py_Initialize`, `_Py_NoneStruct`, ...) but does not
//! link it (pythonfmu issues #202 and #206): inside a Python process (fmpy) the symbols are
//! there, anywhere else `dlopen` fails with "undefined symbol: _Py_NoneStruct". Loading
//! libpython with `RTLD_GLOBAL` first would need code outside Rust's safety checks in this
//! crate, and all such code lives in fmu-core, which holds the FMUs' runtime only. So, before anything else runs (no thread,
//! no unpacked FMU yet), shoal reads the FMUs' binaries without loading them (their ELF
//! dynamic symbols and `DT_NEEDED`, with `object`): of each FMU only the binary its
//! Co-Simulation loads, and of all of them at most [`SCAN_BUDGET_BYTES`] inflated (a zip bomb
//! of binaries once cost ~100 GB and minutes here); when one needs libpython and the process
//! has not loaded it, shoal runs itself again, once, with `LD_PRELOAD` of the libpython that
//! the user's Python uses (`$VIRTUAL_ENV/bin/python3`, else `python3` on `PATH`): the Python
//! that built the FMU and that fmpy would run it in. [`GUARD`] marks the second process, so
//! that it never runs a third. Where no shared libpython is found, the error says why and
//! gives the `LD_PRELOAD=... shoal ...` command to use instead.
//!
//! A binary that lists libpython in `DT_NEEDED` needs the preload too: `dlopen` loads its
//! libpython into the FMU's local scope, and the extension modules the interpreter loads later
//! (`math`, numpy) look their `Py*` symbols up in the global scope, fail to import, and pythonfmu
//! takes the failure into a crash (measured: a patchelf'ed pythonfmu binary). Then the preload
//! must be the library it names, not another version.

use std::collections::BTreeSet;
use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Set (to the preloaded library) in the environment of the process shoal runs again as.
pub const GUARD: &str = "SHOAL_LIBPYTHON_PRELOADED";

/// Most bytes of FMU binaries the pre-scan inflates, all the FMUs of one command together
/// (pythonfmu's binary is 0.3 MB, shoal's about 1 MB): a binary that does not fit in what is
/// left is not read, and left to the loading itself, so that a zip bomb costs no more than this.
pub const SCAN_BUDGET_BYTES: u64 = 256 << 20;

/// How much of modelDescription.xml is read for the Co-Simulation modelIdentifier, which names
/// the one binary loaded (`<CoSimulation>` precedes the unit, type and variable lists).
const XML_HEAD_BYTES: u64 = 1 << 20;

/// What asks the user's Python where its library is: one `key=value` line each.
const QUERY: &str = r#"
import site, sys, sysconfig
v = sysconfig.get_config_var
print("executable=" + sys.executable)
print("version=" + sys.version.split()[0])
for k in ("LIBDIR", "MULTIARCH", "LIBPL", "INSTSONAME", "LDLIBRARY", "Py_ENABLE_SHARED"):
    print(k + "=" + str(v(k) or ""))
# A venv's packages are not on the path of an interpreter embedded in another program.
if sys.prefix != sys.base_prefix:
    print("site=" + ":".join(site.getsitepackages()))
"#;

/// An FMU binary that needs libpython.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Need {
    /// The FMU archive.
    pub fmu: PathBuf,
    /// The archive entry, e.g. `binaries/linux64/TidalCurrent.so`.
    pub binary: String,
    /// Undefined (non-weak) `Py*` / `_Py*` symbols.
    pub symbols: usize,
    /// One of them (`_Py_NoneStruct` when present: the one the loader names).
    pub example: String,
    /// The libpython its `DT_NEEDED` names, if any (e.g. `libpython3.11.so.1.0`).
    pub linked: Option<String>,
}

impl std::fmt::Display for Need {
    /// `FMU: binary needs libpython (...)`: the start of every message about it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} needs libpython ({} undefined Py symbols such as {}; ",
            self.fmu.display(),
            self.binary,
            self.symbols,
            self.example
        )?;
        match &self.linked {
            None => f.write_str("pythonfmu does not link it)"),
            Some(l) => write!(
                f,
                "it links {l}, which dlopen keeps from the modules Python loads)"
            ),
        }
    }
}

/// The FMU files a generic system file names: none for a scenario (its FMUs are shoal's own)
/// or for a file that does not parse (`simulate` reports that itself, with the line).
pub fn system_file_fmus(path: &Path) -> Vec<PathBuf> {
    let Ok(text) = crate::regular_file::read_to_string(path) else {
        return Vec::new();
    };
    if !crate::scenario::is_system_file(&text) {
        return Vec::new();
    }
    let Ok(file) = toml::from_str::<crate::scenario::SystemFile>(&text) else {
        return Vec::new();
    };
    let base = path.parent().unwrap_or(Path::new("."));
    let unique: BTreeSet<PathBuf> = file.component.iter().map(|c| base.join(&c.fmu)).collect();
    unique.into_iter().collect()
}

/// Why shoal cannot load the libpython an FMU needs: the FMU and binary ([`Need`]), the Python
/// asked, the library and what to do instead.
#[derive(Debug, thiserror::Error)]
pub enum PythonHostError {
    /// Run again with `LD_PRELOAD`, the library is still not loaded.
    #[error(
        "{need}, and it is still not loaded after running again with LD_PRELOAD={}: the dynamic loader did not take it (it says why above); run with LD_PRELOAD set to a shared libpython that loads: {workaround}",
        preload.display()
    )]
    StillNotLoaded {
        /// The FMU's need (boxed: the largest part).
        need: Box<Need>,
        /// The library preloaded.
        preload: PathBuf,
        /// How to run shoal instead.
        workaround: String,
    },
    /// The Python on PATH cannot say where its shared libpython is.
    #[error("{need}: {source}; {workaround}")]
    Python {
        /// The FMU's need (boxed: the largest part).
        need: Box<Need>,
        /// Why.
        source: PyConfigError,
        /// How to run shoal instead.
        workaround: String,
    },
    /// The Python on PATH has another libpython than the one the FMU links.
    #[error(
        "{need}, but {python} (Python {version}) has {}: preloading another libpython than the one the FMU links would put two interpreters in one process; {workaround}",
        lib.display()
    )]
    OtherLibpython {
        /// The FMU's need (boxed: the largest part).
        need: Box<Need>,
        /// The interpreter.
        python: String,
        /// Its version.
        version: String,
        /// Its shared libpython.
        lib: PathBuf,
        /// How to run shoal instead.
        workaround: String,
    },
    /// shoal cannot find its own executable to run again.
    #[error("{need}: cannot find shoal's own executable to run it again: {source}")]
    NoExecutable {
        /// The FMU's need (boxed: the largest part).
        need: Box<Need>,
        /// Why.
        source: std::io::Error,
    },
    /// Running shoal again failed.
    #[error(
        "{need}: cannot run {} again with LD_PRELOAD={}: {source}",
        exe.display(),
        lib.display()
    )]
    Exec {
        /// The FMU's need (boxed: the largest part).
        need: Box<Need>,
        /// shoal's executable.
        exe: PathBuf,
        /// The library to preload.
        lib: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Why a Python cannot name its shared libpython.
#[derive(Debug, thiserror::Error)]
pub enum PyConfigError {
    /// The interpreter cannot be run.
    #[error(
        "cannot run {} to find its libpython: {source} (activate the venv the FMU was built in, or put a python3 on PATH)",
        python.display()
    )]
    Run {
        /// The interpreter.
        python: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Its sysconfig query failed.
    #[error("{} -c (sysconfig query) failed with {status}: {stderr}", python.display())]
    Query {
        /// The interpreter.
        python: PathBuf,
        /// How it exited.
        status: std::process::ExitStatus,
        /// What it wrote to stderr (trimmed).
        stderr: String,
    },
    /// A static-only build.
    #[error(
        "{who} has no shared libpython (Py_ENABLE_SHARED = {}, LDLIBRARY = {ldlibrary:?}): it was built static-only, and a pythonfmu FMU needs the shared library (a Python built with --enable-shared, e.g. Debian's libpython3.X package or pyenv with PYTHON_CONFIGURE_OPTS=--enable-shared)",
        u8::from(*shared)
    )]
    StaticOnly {
        /// The interpreter and its version.
        who: String,
        /// `Py_ENABLE_SHARED`.
        shared: bool,
        /// `LDLIBRARY`.
        ldlibrary: String,
    },
    /// The shared library it names is in none of its folders.
    #[error(
        "{who} names its shared libpython {name:?}, but it is in none of {}",
        tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    NotFound {
        /// The interpreter and its version.
        who: String,
        /// The library's name.
        name: String,
        /// The paths tried.
        tried: Vec<PathBuf>,
    },
}

/// Makes sure libpython is loaded when one of `fmus` needs it: returns at once when none does
/// or the process has it, else runs shoal again with `LD_PRELOAD` (and does not return), or
/// says why it cannot.
pub fn ensure_libpython(fmus: &[PathBuf]) -> Result<(), PythonHostError> {
    let mut budget = SCAN_BUDGET_BYTES;
    let Some(need) = fmus
        .iter()
        .find_map(|f| match needs_libpython(f, &mut budget) {
            Scan::Needs(need) => Some(Box::new(need)),
            Scan::NoNeed => None,
            Scan::OverBudget(binary) => {
                crate::interrupt::say_err(&format!(
                    "shoal: {}: {binary} was not read for its libpython need: it does not fit in \
                 what is left of the pre-scan's {} MiB",
                    f.display(),
                    SCAN_BUDGET_BYTES >> 20
                ));
                None
            }
        })
    else {
        return Ok(());
    };
    let loaded = libpython_loaded();
    if loaded == Some(true) {
        return Ok(());
    }
    let what = need.to_string();
    if let Some(lib) = std::env::var_os(GUARD) {
        if loaded.is_none() {
            // No /proc to look in: trust the preload made for this very purpose.
            return Ok(());
        }
        return Err(PythonHostError::StillNotLoaded {
            need,
            preload: PathBuf::from(lib),
            workaround: workaround(),
        });
    }
    let python = python();
    let cfg = PyConfig::query(&python).and_then(|cfg| Ok((cfg.libpython()?, cfg)));
    let (lib, cfg) = match cfg {
        Ok(found) => found,
        Err(source) => {
            return Err(PythonHostError::Python {
                need,
                source,
                workaround: workaround(),
            });
        }
    };
    if let Some(linked) = &need.linked
        && lib
            .file_name()
            .is_none_or(|f| f.to_string_lossy() != *linked)
    {
        return Err(PythonHostError::OtherLibpython {
            need,
            python: cfg.executable,
            version: cfg.version,
            lib,
            workaround: workaround(),
        });
    }
    crate::interrupt::say_err(&format!(
        "shoal: {what}: running again with LD_PRELOAD={} (the library of {}, Python {})",
        lib.display(),
        cfg.executable,
        cfg.version
    ));
    let mut preload = OsString::from(&lib);
    if let Some(old) = std::env::var_os("LD_PRELOAD").filter(|o| !o.is_empty()) {
        preload.push(":");
        preload.push(old);
    }
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        Err(source) => return Err(PythonHostError::NoExecutable { need, source }),
    };
    let mut args = std::env::args_os();
    let mut cmd = Command::new(&exe);
    if let Some(arg0) = args.next() {
        cmd.arg0(arg0);
    }
    cmd.args(args).env("LD_PRELOAD", preload).env(GUARD, &lib);
    if let Some(site) = &cfg.site {
        let mut path = OsString::from(site);
        if let Some(old) = std::env::var_os("PYTHONPATH").filter(|o| !o.is_empty()) {
            path.push(":");
            path.push(old);
        }
        cmd.env("PYTHONPATH", path);
    }
    // `exec` returns only when it failed.
    let source = cmd.exec();
    Err(PythonHostError::Exec {
        need,
        exe,
        lib,
        source,
    })
}

/// What the pre-scan found in one FMU.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scan {
    /// Its binary needs libpython.
    Needs(Need),
    /// It does not, or the file cannot be read (loading it reports that, with the archive
    /// rules' own words).
    NoNeed,
    /// Its binary (this archive entry) is larger than what is left of the budget.
    OverBudget(String),
}

/// The libpython need of the binary an FMU's Co-Simulation loads (FMI 2.0's `linux64`, FMI
/// 3.0's `x86_64-linux`, as pythonfmu3 writes them), read within `budget` bytes, which it
/// reduces by what it inflated.
pub fn needs_libpython(fmu: &Path, budget: &mut u64) -> Scan {
    let Ok(mut archive) = crate::archive::Archive::open(fmu) else {
        return Scan::NoNeed;
    };
    let head = archive.read_prefix(crate::archive::MODEL_DESCRIPTION, XML_HEAD_BYTES);
    let Some(binary) = head.ok().flatten().and_then(|h| co_simulation_binary(&h)) else {
        return Scan::NoNeed;
    };
    let Some(declared) = archive.declared_size(&binary) else {
        return Scan::NoNeed;
    };
    if declared > *budget {
        return Scan::OverBudget(binary);
    }
    // No more than the header declares streams (the reader counts), so that is what it costs.
    *budget -= declared;
    let Ok(Some(bytes)) = archive.read(&binary, declared) else {
        return Scan::NoNeed;
    };
    match python_symbols(&bytes) {
        Ok(Some(need)) => Scan::Needs(Need {
            fmu: fmu.to_owned(),
            binary,
            ..need
        }),
        _ => Scan::NoNeed,
    }
}

/// The archive entry of the Co-Simulation binary that the head of modelDescription.xml names:
/// `binaries/<platform>/<modelIdentifier>.so` for the FMI version of its root element; `None`
/// when the head holds no `<CoSimulation>` before `<ModelVariables>`.
fn co_simulation_binary(head: &[u8]) -> Option<String> {
    use quick_xml::events::Event;
    // The head may end inside a character, or inside an element (then no event completes).
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        Err(e) => std::str::from_utf8(&head[..e.valid_up_to()]).ok()?,
    };
    let mut r = quick_xml::Reader::from_str(text);
    let mut platform = None;
    loop {
        let e = match r.read_event().ok()? {
            Event::Start(e) | Event::Empty(e) => e,
            Event::Eof => return None,
            _ => continue,
        };
        let attr = |key: &str| -> Option<String> {
            let a = e.try_get_attribute(key).ok()??;
            let v = a
                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                .ok()?;
            Some(v.into_owned())
        };
        match (platform, AsRef::<str>::as_ref(&e.name())) {
            (None, _) => {
                let v = attr("fmiVersion")?;
                platform = Some(if v.starts_with("3.") {
                    crate::fmi_version::FMI3_PLATFORM
                } else {
                    "linux64"
                });
            }
            (Some(p), "CoSimulation") => {
                let id = attr("modelIdentifier")?;
                return Some(format!("binaries/{p}/{id}.so"));
            }
            (Some(_), "ModelVariables") => return None,
            _ => {}
        }
    }
}

/// The undefined, non-weak `Py*` / `_Py*` dynamic symbols of an ELF shared library, and the
/// libpython its `DT_NEEDED` names (`fmu` and `binary` left empty), or `None` when it has no
/// such symbol.
pub fn python_symbols(elf: &[u8]) -> Result<Option<Need>, object::Error> {
    use object::Object;
    use object::read::NameOrOrdinal;
    let file = object::File::parse(elf)?;
    let mut linked = None;
    for lib in file.import_libraries()? {
        let name = lib?.name();
        if is_libpython(name) {
            linked = Some(String::from_utf8_lossy(name).into_owned());
        }
    }
    let mut names = Vec::new();
    for import in file.imports()? {
        let import = import?;
        if let (false, NameOrOrdinal::Name(name)) = (import.is_weak(), import.name())
            && (name.starts_with(b"Py") || name.starts_with(b"_Py"))
        {
            names.push(String::from_utf8_lossy(name).into_owned());
        }
    }
    let example = names
        .iter()
        .find(|n| *n == "_Py_NoneStruct")
        .or(names.first())
        .cloned();
    Ok(example.map(|example| Need {
        fmu: PathBuf::new(),
        binary: String::new(),
        symbols: names.len(),
        example,
        linked,
    }))
}

/// A file name (or path) that is a libpython shared library.
fn is_libpython(name: &[u8]) -> bool {
    let file = name.rsplit(|&b| b == b'/').next().unwrap_or(name);
    file.starts_with(b"libpython") && file.windows(3).any(|w| w == b".so")
}

/// Whether this process has libpython mapped (`None`: no /proc/self/maps to tell).
fn libpython_loaded() -> Option<bool> {
    let maps = std::fs::read("/proc/self/maps").ok()?;
    Some(maps.split(|&b| b == b'\n').any(|line| {
        line.rsplit(|&b| b == b' ')
            .next()
            .is_some_and(|path| path.starts_with(b"/") && is_libpython(path))
    }))
}

/// The user's Python: the active venv's, else `python3` on `PATH`.
fn python() -> PathBuf {
    if let Some(venv) = std::env::var_os("VIRTUAL_ENV") {
        let p = Path::new(&venv).join("bin").join("python3");
        if p.is_file() {
            return p;
        }
    }
    PathBuf::from("python3")
}

/// The command line to run instead: this one with `LD_PRELOAD` in front.
fn workaround() -> String {
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    format!(
        "to run it by hand: LD_PRELOAD=/path/to/libpython3.X.so.1.0 {}",
        args.join(" ")
    )
}

/// What the user's Python says about its library (sysconfig).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PyConfig {
    /// The Python executable asked (`sys.executable`).
    pub executable: String,
    /// Its version, `major.minor`.
    pub version: String,
    /// `sysconfig`'s `LIBDIR`: where a shared libpython is installed.
    pub libdir: String,
    /// `MULTIARCH`, e.g. `x86_64-linux-gnu` (Debian's library subfolder).
    pub multiarch: String,
    /// `LIBPL`: the folder of the static library and its config.
    pub libpl: String,
    /// `INSTSONAME`: the shared library's soname, e.g. `libpython3.11.so.1.0`.
    pub instsoname: String,
    /// `LDLIBRARY`: the library the interpreter links (a `.a` for a static-only build).
    pub ldlibrary: String,
    /// `Py_ENABLE_SHARED`: whether a shared libpython was built at all.
    pub shared: bool,
    /// A venv's site-packages (`:`-separated), for the embedded interpreter's `PYTHONPATH`.
    pub site: Option<String>,
}

impl PyConfig {
    fn query(python: &Path) -> Result<Self, PyConfigError> {
        let out = Command::new(python)
            .args(["-I", "-c", QUERY])
            .output()
            .map_err(|source| PyConfigError::Run {
                python: python.to_owned(),
                source,
            })?;
        if !out.status.success() {
            return Err(PyConfigError::Query {
                python: python.to_owned(),
                status: out.status,
                stderr: String::from_utf8_lossy(&out.stderr).trim().to_owned(),
            });
        }
        Ok(Self::parse(&String::from_utf8_lossy(&out.stdout)))
    }

    fn parse(text: &str) -> Self {
        let mut c = PyConfig::default();
        for (k, v) in text.lines().filter_map(|l| l.split_once('=')) {
            let v = v.to_owned();
            match k {
                "executable" => c.executable = v,
                "version" => c.version = v,
                "LIBDIR" => c.libdir = v,
                "MULTIARCH" => c.multiarch = v,
                "LIBPL" => c.libpl = v,
                "INSTSONAME" => c.instsoname = v,
                "LDLIBRARY" => c.ldlibrary = v,
                "Py_ENABLE_SHARED" => c.shared = v == "1",
                "site" => c.site = Some(v).filter(|s| !s.is_empty()),
                _ => {}
            }
        }
        c
    }

    /// The shared libpython file: `INSTSONAME` (the name the loader wants), else `LDLIBRARY`,
    /// in `LIBDIR`, `LIBDIR/MULTIARCH` (Debian) or `LIBPL`.
    pub fn libpython(&self) -> Result<PathBuf, PyConfigError> {
        let who = format!("{} (Python {})", self.executable, self.version);
        let names: Vec<&str> = [&self.instsoname, &self.ldlibrary]
            .into_iter()
            .map(String::as_str)
            .filter(|n| is_libpython(n.as_bytes()))
            .collect();
        if names.is_empty() {
            return Err(PyConfigError::StaticOnly {
                who,
                shared: self.shared,
                ldlibrary: self.ldlibrary.clone(),
            });
        }
        let dirs: Vec<PathBuf> = [
            PathBuf::from(&self.libdir),
            Path::new(&self.libdir).join(&self.multiarch),
            PathBuf::from(&self.libpl),
        ]
        .into_iter()
        .filter(|d| d.is_absolute())
        .collect();
        let tried: Vec<PathBuf> = names
            .iter()
            .flat_map(|n| dirs.iter().map(move |d| d.join(n)))
            .collect();
        match tried.iter().find(|p| p.is_file()) {
            Some(found) => Ok(found.clone()),
            None => Err(PyConfigError::NotFound {
                who,
                name: names[0].to_owned(),
                tried,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(dir: &Path, instsoname: &str, ldlibrary: &str) -> PyConfig {
        PyConfig {
            executable: "/opt/py/bin/python3".into(),
            version: "3.11.7".into(),
            libdir: dir.join("lib").display().to_string(),
            multiarch: "x86_64-linux-gnu".into(),
            libpl: dir.join("lib/python3.11/config").display().to_string(),
            instsoname: instsoname.into(),
            ldlibrary: ldlibrary.into(),
            shared: ldlibrary.ends_with(".so"),
            site: None,
        }
    }

    #[test]
    fn finds_the_soname_in_libdir_or_the_multiarch_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let c = config(tmp.path(), "libpython3.11.so.1.0", "libpython3.11.so");
        let e = c.libpython().unwrap_err();
        // Both names (INSTSONAME, LDLIBRARY) in LIBDIR, LIBDIR/MULTIARCH and LIBPL.
        assert!(
            matches!(&e, PyConfigError::NotFound { name, tried, .. }
                if name == "libpython3.11.so.1.0" && tried.len() == 6),
            "{e:?}"
        );
        let e = e.to_string();
        assert!(
            e.contains("in none of") && e.contains("x86_64-linux-gnu"),
            "{e}"
        );
        // Debian: LIBDIR = /usr/lib, the library in /usr/lib/x86_64-linux-gnu.
        let multi = tmp.path().join("lib/x86_64-linux-gnu");
        std::fs::create_dir_all(&multi).unwrap();
        std::fs::write(multi.join("libpython3.11.so.1.0"), b"").unwrap();
        assert_eq!(c.libpython().unwrap(), multi.join("libpython3.11.so.1.0"));
        // pyenv: in LIBDIR itself, which is tried first.
        std::fs::write(tmp.path().join("lib/libpython3.11.so.1.0"), b"").unwrap();
        assert_eq!(
            c.libpython().unwrap(),
            tmp.path().join("lib/libpython3.11.so.1.0")
        );
    }

    #[test]
    fn a_static_only_python_is_named_with_the_cause() {
        let tmp = tempfile::tempdir().unwrap();
        let c = config(tmp.path(), "libpython3.11.a", "libpython3.11.a");
        let e = c.libpython().unwrap_err();
        assert!(matches!(
            &e,
            PyConfigError::StaticOnly { shared: false, .. }
        ));
        let e = e.to_string();
        assert!(
            e.contains("/opt/py/bin/python3 (Python 3.11.7) has no shared libpython")
                && e.contains("Py_ENABLE_SHARED = 0")
                && e.contains("--enable-shared"),
            "{e}"
        );
    }

    #[test]
    fn the_query_output_is_parsed() {
        let c = PyConfig::parse(
            "executable=/v/bin/python3\nversion=3.11.7\nLIBDIR=/usr/lib\nMULTIARCH=x86_64-linux-gnu\n\
             LIBPL=/usr/lib/python3.11/config\nINSTSONAME=libpython3.11.so.1.0\n\
             LDLIBRARY=libpython3.11.so\nPy_ENABLE_SHARED=1\nsite=/v/lib/python3.11/site-packages\n",
        );
        assert_eq!(c.libdir, "/usr/lib");
        assert_eq!(c.instsoname, "libpython3.11.so.1.0");
        assert!(c.shared);
        assert_eq!(c.site.as_deref(), Some("/v/lib/python3.11/site-packages"));
    }

    #[test]
    fn libpython_names() {
        assert!(is_libpython(b"libpython3.11.so.1.0"));
        assert!(is_libpython(b"/usr/lib/x86_64-linux-gnu/libpython3.so"));
        assert!(!is_libpython(b"libpython3.11.a"));
        assert!(!is_libpython(b"libpthread.so.0"));
    }

    #[test]
    fn the_binary_scanned_is_the_one_co_simulation_loads() {
        let fmi2 = br#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}">
<ModelExchange modelIdentifier="me"/><CoSimulation modelIdentifier="Tide"/>
<ModelVariables>"#;
        assert_eq!(
            co_simulation_binary(fmi2).as_deref(),
            Some("binaries/linux64/Tide.so")
        );
        let fmi3 = br#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
<CoSimulation modelIdentifier="grid"></CoSimulation>"#;
        assert_eq!(
            co_simulation_binary(fmi3).as_deref(),
            Some("binaries/x86_64-linux/grid.so")
        );
        // Model Exchange only; a head cut before the element ends; no XML at all.
        let me = br#"<fmiModelDescription fmiVersion="2.0"><ModelExchange modelIdentifier="me"/>
<ModelVariables><CoSimulation modelIdentifier="late"/>"#;
        assert_eq!(co_simulation_binary(me), None);
        assert_eq!(co_simulation_binary(&fmi2[..fmi2.len() - 60]), None);
        assert_eq!(co_simulation_binary(b"\xff\xfe not XML"), None);
    }

    #[test]
    fn shoals_own_binary_needs_no_libpython() {
        let me = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        assert_eq!(python_symbols(&me).unwrap(), None);
        assert!(python_symbols(b"not an ELF file").is_err());
    }
}
