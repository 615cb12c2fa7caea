//! `report.html`: one page that needs nothing else, with every figure inline, the
//! configuration, and the best parameter sets with their terms.

use crate::figure::Rendered;
use std::fmt::Write;

/// Text for HTML: the five characters that could end an element or an attribute, escaped.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&#39;")
}

/// A page section: a heading and HTML below it.
pub struct Section {
    pub heading: String,
    pub html: String,
}

pub fn page(title: &str, figures: &[Rendered], sections: &[Section]) -> String {
    let mut html = String::new();
    let _ = write!(
        html,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\n<style>\
         body{{font-family:sans-serif;margin:2em auto;max-width:1040px;color:#222}}\
         figure{{margin:1.5em 0}} figcaption{{font-weight:bold;margin-bottom:.4em}}\
         table{{border-collapse:collapse;font-size:90%}} td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}\
         pre{{background:#f6f6f6;padding:.8em;overflow:auto;font-size:85%}}</style></head><body>\n<h1>{}</h1>\n",
        escape(title),
        escape(title)
    );
    for figure in figures {
        let _ = write!(
            html,
            "<figure id=\"{}\"><figcaption>{}</figcaption>\n{}\n</figure>\n",
            figure.name,
            escape(&figure.title),
            figure.svg
        );
    }
    for section in sections {
        let _ = write!(html, "<h2>{}</h2>\n{}\n", escape(&section.heading), section.html);
    }
    html.push_str("</body></html>\n");
    html
}

/// A table from a header row and rows of cells (already text).
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut html = String::from("<table><tr>");
    for cell in header {
        let _ = write!(html, "<th>{}</th>", escape(cell));
    }
    html.push_str("</tr>\n");
    for row in rows {
        html.push_str("<tr>");
        for cell in row {
            let _ = write!(html, "<td>{}</td>", escape(cell));
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</table>");
    html
}

pub fn json_block(value: &serde_json::Value) -> String {
    format!("<pre>{}</pre>", escape(&serde_json::to_string_pretty(value).unwrap_or_default()))
}
