//! What both standards' generated files share: XML escaping and number formatting, the start
//! value read from a fresh model, unit definitions, the drift check of checked-in files, and
//! the token a serialized state carries (the GUID or instantiation token of
//! [`crate::fmi2::xml`] / [`crate::fmi3::xml`]).

use crate::model::Model;
use crate::status::Standard;
use crate::variables::{Accessor, BaseType, UnitDefinition};
use std::fmt::Write;

/// Escapes text for an XML attribute or element.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            c => out.push(c),
        }
    }
    out
}

/// Formats a Real so that it parses back to the same `f64` (shortest round-trip form;
/// exponent notation for very small or large magnitudes).
pub fn real(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e6).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The start attribute of a variable, read from a freshly created model.
pub fn start_attribute<M>(accessor: &Accessor<M>, model: &M, name: &str) -> String {
    let missing = format!("variable {name} needs a start value but its getter returned None");
    match accessor {
        Accessor::Real { get, .. } => real(get(model).expect(&missing)),
        Accessor::Integer { get, .. } => get(model).expect(&missing).to_string(),
        Accessor::Boolean { get, .. } => get(model).expect(&missing).to_string(),
        Accessor::String { get, .. } => escape(&get(model).expect(&missing)),
    }
}

/// One `<Unit>` element of `UnitDefinitions` (the same in FMI 2.0 and 3.0).
pub fn unit_element(out: &mut String, unit: &UnitDefinition) {
    let _ = write!(out, "    <Unit name=\"{}\">", escape(unit.name));
    let mut base = String::new();
    for (name, e) in UnitDefinition::BASE_UNITS.iter().zip(unit.exponents) {
        if e != 0 {
            let _ = write!(base, " {name}=\"{e}\"");
        }
    }
    let _ = writeln!(out, "<BaseUnit{base}/></Unit>");
}

/// The FMU's identity in `standard`: the FMI 2.0 GUID or the FMI 3.0 instantiation token.
pub fn token<M: Model>(standard: Standard) -> &'static str {
    match standard {
        Standard::Fmi2 => crate::fmi2::xml::guid::<M>(),
        Standard::Fmi3 => crate::fmi3::xml::instantiation_token::<M>(),
    }
}

/// A UUID-formatted digest of `text` (SHA-256, first 16 bytes), in braces.
pub fn digest_uuid(text: &str) -> String {
    use sha2::{Digest, Sha256};
    let digest = Sha256::digest(text.as_bytes());
    let h: String = digest.iter().take(16).map(|b| format!("{b:02x}")).collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

/// documentation/index.html: the model's description, `intro` (HTML: the standard and the
/// FMU's identity), the model's own sections and its variable table, types named by
/// `type_name`.
pub fn documentation_page<M: Model>(
    intro: &str,
    type_name: fn(BaseType) -> &'static str,
) -> String {
    let info = M::info();
    let model = M::new();
    let mut h = String::new();
    let id = escape(info.model_identifier);
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{id}</title>\n\
         <style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 6px;\
         text-align:left}}</style></head>\n<body>\n<h1>{id}</h1>\n<p>{}</p>",
        escape(info.description)
    );
    h.push_str(intro);
    h.push('\n');
    h.push_str(info.documentation);
    let _ = writeln!(
        h,
        "<table>\n<tr><th>name</th><th>vr</th><th>type</th><th>causality</th>\
         <th>variability</th><th>start</th><th>unit</th><th>description</th></tr>"
    );
    for v in info.variables {
        let start = if v.has_start() {
            start_attribute(&v.accessor, &model, v.name)
        } else {
            String::new()
        };
        let _ = writeln!(
            h,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(v.name),
            v.value_reference,
            type_name(v.accessor.base_type()),
            v.causality.as_str(),
            v.variability.as_str(),
            start,
            escape(v.unit.unwrap_or("")),
            escape(v.description)
        );
    }
    let _ = writeln!(h, "</table>\n</body>\n</html>");
    h
}

/// Compares `path` with the generated `expected` text; with `HARPOON_BLESS=1` (re)writes it.
/// Returns a message describing the drift and how to regenerate.
pub fn check_or_bless(path: &std::path::Path, expected: &str) -> Result<(), String> {
    let bless = std::env::var("HARPOON_BLESS").is_ok_and(|v| v == "1");
    let current = std::fs::read_to_string(path).ok();
    if current.as_deref() == Some(expected) {
        return Ok(());
    }
    if bless {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        std::fs::write(path, expected).map_err(|e| format!("{}: {e}", path.display()))?;
        return Ok(());
    }
    Err(format!(
        "{} is {} the variable table. Regenerate it with\n    HARPOON_BLESS=1 cargo test -p \
         harpoon-plant -p harpoon-controller model_description\nand commit the result.",
        path.display(),
        if current.is_some() {
            "out of date with"
        } else {
            "missing; it is generated from"
        }
    ))
}
