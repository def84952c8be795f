//! The static files, compiled into the binary: the pages, their script and style, and three.js
//! (npm package `three` 0.187.0, MIT, `assets/three/LICENSE`), so nothing comes from a CDN.

/// `(content type, bytes)` of asset `name`.
pub(crate) fn get(name: &str) -> Option<(&'static str, &'static [u8])> {
    const JS: &str = "text/javascript; charset=utf-8";
    const HTML: &str = "text/html; charset=utf-8";
    Some(match name {
        "index.html" => (HTML, include_bytes!("../assets/index.html")),
        "participant.html" => (HTML, include_bytes!("../assets/participant.html")),
        "experimenter.html" => (HTML, include_bytes!("../assets/experimenter.html")),
        "watch.html" => (HTML, include_bytes!("../assets/watch.html")),
        "participant.js" => (JS, include_bytes!("../assets/participant.js")),
        "watch.js" => (JS, include_bytes!("../assets/watch.js")),
        "common.js" => (JS, include_bytes!("../assets/common.js")),
        "experimenter.js" => (JS, include_bytes!("../assets/experimenter.js")),
        "style.css" => (
            "text/css; charset=utf-8",
            include_bytes!("../assets/style.css"),
        ),
        "three/three.module.js" => (JS, include_bytes!("../assets/three/three.module.js")),
        "three/three.core.js" => (JS, include_bytes!("../assets/three/three.core.js")),
        "three/LICENSE" => (
            "text/plain; charset=utf-8",
            include_bytes!("../assets/three/LICENSE"),
        ),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::get;

    /// The pages' own scripts and markup never hand a string to the HTML parser: no
    /// `innerHTML`, `outerHTML`, `insertAdjacentHTML`, `document.write` or inline handler, so no
    /// server text or stored value (an id from a recruitment link) can become markup.
    #[test]
    fn the_pages_never_parse_text_as_html() {
        for name in [
            "participant.js",
            "watch.js",
            "common.js",
            "experimenter.js",
            "participant.html",
            "watch.html",
            "experimenter.html",
            "index.html",
        ] {
            let (_, bytes) = get(name).unwrap();
            let text = std::str::from_utf8(bytes).unwrap();
            for sink in [
                "innerHTML",
                "outerHTML",
                "insertAdjacentHTML",
                "document.write",
                "onerror=",
                "onclick=",
                "onload=",
            ] {
                assert!(!text.contains(sink), "{name} uses `{sink}`");
            }
        }
    }
}
