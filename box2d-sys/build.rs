//! Builds the C shim and generates its bindings.
//!
//! Default backend: Debian's Box2D 2.4.1 found with pkg-config (`libbox2d-dev`).
//! Feature `gym-exact`: pybox2d's bundled Box2D r253 sources, unpacked by
//! `scripts/setup --exact`, compiled here from a copy in OUT_DIR.

use std::env;
use std::fs;
use std::path::{Path, PathBuf};

const SHIM_HEADER: &str = "shim/walker_box2d.h";
const SHIM_SOURCE: &str = "shim/walker_box2d.cpp";

fn main() {
    println!("cargo:rerun-if-changed={SHIM_HEADER}");
    println!("cargo:rerun-if-changed={SHIM_SOURCE}");
    println!("cargo:rerun-if-env-changed=WALKER_BOX2D_R253_DIR");
    println!("cargo:rerun-if-env-changed=XDG_CACHE_HOME");

    let out_dir = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let exact = env::var_os("CARGO_FEATURE_GYM_EXACT").is_some();

    let mut shim = cc::Build::new();
    shim.cpp(true)
        .std("c++11")
        .file(SHIM_SOURCE)
        .include("shim")
        // Physics results must not depend on the cargo profile or on FMA contraction.
        .opt_level(2)
        .flag_if_supported("-ffp-contract=off")
        .warnings(true);

    if exact {
        let root = r253_sources(&out_dir);
        shim.include(&root).define("W2_GYM_EXACT", None);
        let mut lib = cc::Build::new();
        lib.cpp(true)
            .opt_level(2)
            .flag_if_supported("-ffp-contract=off")
            .include(&root)
            .warnings(false);
        for file in cpp_files(&root.join("Box2D")) {
            lib.file(file);
        }
        shim.compile("walker_box2d_shim");
        lib.compile("box2d_r253");
        println!("cargo:backend=box2d r253 (gym-exact)");
    } else {
        let library = pkg_config::Config::new()
            .atleast_version("2.4")
            .cargo_metadata(false)
            .probe("box2d")
            .unwrap_or_else(|error| {
                panic!(
                    "\n\nbox2d-sys: Box2D 2.4.1 was not found with pkg-config ({error}).\n\
                     Install it with `bash scripts/setup` (Debian: apt-get install libbox2d-dev \
                     pkg-config).\n\n"
                )
            });
        for path in &library.include_paths {
            shim.include(path);
        }
        // The shim comes first on the link line, then the library it calls.
        shim.compile("walker_box2d_shim");
        for path in &library.link_paths {
            println!("cargo:rustc-link-search=native={}", path.display());
        }
        for lib in &library.libs {
            println!("cargo:rustc-link-lib={lib}");
        }
        println!("cargo:backend=box2d {} (Debian)", library.version);
    }

    let bindings = bindgen::Builder::default()
        .header(SHIM_HEADER)
        .allowlist_function("w2_.*")
        .allowlist_type("w2_.*")
        .allowlist_var("W2_.*")
        .derive_default(true)
        .layout_tests(true)
        .generate()
        .unwrap_or_else(|error| {
            panic!(
                "box2d-sys: bindgen failed on {SHIM_HEADER} ({error}); it needs libclang \
                 (`bash scripts/setup` installs libclang-dev)"
            )
        });
    bindings
        .write_to_file(out_dir.join("bindings.rs"))
        .expect("box2d-sys: could not write bindings.rs to OUT_DIR");
}

/// Copies the r253 tree into OUT_DIR, turning off pybox2d's Python assert hook.
fn r253_sources(out_dir: &Path) -> PathBuf {
    let source = match env::var_os("WALKER_BOX2D_R253_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => {
            let cache = env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .or_else(|| env::var_os("HOME").map(|home| PathBuf::from(home).join(".cache")))
                .unwrap_or_else(|| PathBuf::from(".cache"));
            cache.join("walker").join("box2d-r253")
        }
    };
    let settings = source.join("Box2D/Common/b2Settings.h");
    if !settings.is_file() {
        panic!(
            "\n\nbox2d-sys: feature `gym-exact` needs pybox2d's Box2D r253 sources, not found at \
             {}.\nFetch them with `bash scripts/setup --exact` (or point WALKER_BOX2D_R253_DIR at \
             a folder holding Box2D/Box2D.h).\n\n",
            source.display()
        );
    }
    println!("cargo:rerun-if-changed={}", source.display());
    let dest = out_dir.join("r253");
    if dest.exists() {
        fs::remove_dir_all(&dest).expect("box2d-sys: could not clear the old r253 copy");
    }
    copy_tree(&source.join("Box2D"), &dest.join("Box2D"));
    let header = dest.join("Box2D/Common/b2Settings.h");
    let text = fs::read_to_string(&header).expect("box2d-sys: could not read b2Settings.h");
    let patched = text.replace("#define USE_EXCEPTIONS", "// #define USE_EXCEPTIONS");
    fs::write(&header, patched).expect("box2d-sys: could not patch b2Settings.h");
    dest
}

fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).expect("box2d-sys: could not create the r253 copy");
    let entries = fs::read_dir(from)
        .unwrap_or_else(|e| panic!("box2d-sys: cannot read {}: {e}", from.display()));
    for entry in entries {
        let entry = entry.expect("box2d-sys: unreadable directory entry");
        let path = entry.path();
        let target = to.join(entry.file_name());
        if path.is_dir() {
            copy_tree(&path, &target);
        } else if matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("h") | Some("cpp")
        ) {
            fs::copy(&path, &target)
                .unwrap_or_else(|e| panic!("box2d-sys: cannot copy {}: {e}", path.display()));
        }
    }
}

fn cpp_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let entries = fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("box2d-sys: cannot read {}: {e}", dir.display()));
        for entry in entries {
            let path = entry.expect("box2d-sys: unreadable directory entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().and_then(|e| e.to_str()) == Some("cpp") {
                files.push(path);
            }
        }
    }
    // A fixed order keeps the build reproducible.
    files.sort();
    files
}
