#include "axisid/report/report.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "axisid/axis/errors.hpp"
#include "axisid/axis/file_io.hpp"

namespace axisid::report {

namespace fs = std::filesystem;

std::string html_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string html_number(double v, const char* printf_format) {
  if (std::isnan(v)) return "&ndash;";
  char buf[48];
  std::snprintf(buf, sizeof buf, printf_format, v);
  return buf;
}

namespace {

std::string table_open(const std::string& caption) {
  return "<table>\n" +
         (caption.empty() ? std::string() : "<caption>" + html_escape(caption) + "</caption>\n");
}

/// Relative path of `p` from `dir`, refused when it leaves `dir`.
std::string relative_inside(const fs::path& p, const fs::path& dir) {
  const fs::path rel =
      fs::absolute(p).lexically_normal().lexically_relative(fs::absolute(dir).lexically_normal());
  if (rel.empty() || *rel.begin() == "..") {
    throw std::invalid_argument("report: figure " + p.string() + " is not inside " + dir.string());
  }
  return rel.generic_string();
}

}  // namespace

HtmlReport::HtmlReport(std::string title) : title_(std::move(title)) {}

void HtmlReport::add_section(const std::string& heading) {
  blocks_.push_back({Block::Kind::section, heading, 0, ""});
}

void HtmlReport::add_paragraph(const std::string& text) {
  blocks_.push_back({Block::Kind::paragraph, text, 0, ""});
}

void HtmlReport::add_parameter_table(const std::string& caption,
                                     const std::vector<ParameterRow>& rows) {
  std::string t = table_open(caption);
  t += "<tr><th>parameter</th><th>unit</th><th>value</th><th>std</th><th>95 % interval</th>"
       "<th>fixed</th></tr>\n";
  for (const auto& r : rows) {
    std::string ci = "&ndash;";
    if (!std::isnan(r.ci_low) && !std::isnan(r.ci_high)) {
      ci = std::string("[")
               .append(html_number(r.ci_low))
               .append(", ")
               .append(html_number(r.ci_high))
               .append("]");
    }
    t += "<tr><td>" + html_escape(r.name) + "</td><td>" + html_escape(r.unit) + "</td><td>" +
         html_number(r.value, "%.8g") + "</td><td>" + html_number(r.std, "%.3g") + "</td><td>" +
         ci + "</td><td>" + (r.fixed ? "yes" : "no") + "</td></tr>\n";
  }
  blocks_.push_back({Block::Kind::raw, t + "</table>\n", 0, ""});
}

void HtmlReport::add_table(const std::string& caption, const std::vector<std::string>& header,
                           const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::vector<std::string>> html_rows;
  html_rows.reserve(rows.size());
  for (const auto& r : rows) {
    auto& cells = html_rows.emplace_back();
    cells.reserve(r.size());
    for (const auto& c : r) cells.push_back(html_escape(c));
  }
  add_html_table(caption, header, html_rows);
}

void HtmlReport::add_html_table(const std::string& caption, const std::vector<std::string>& header,
                                const std::vector<std::vector<std::string>>& html_rows) {
  std::string t = table_open(caption) + "<tr>";
  for (const auto& h : header) t += "<th>" + html_escape(h) + "</th>";
  t += "</tr>\n";
  for (const auto& r : html_rows) {
    if (r.size() != header.size()) {
      throw std::invalid_argument("HtmlReport::add_table: a row has " + std::to_string(r.size()) +
                                  " cells, the header " + std::to_string(header.size()));
    }
    t += "<tr>";
    for (const auto& c : r) t += "<td>" + c + "</td>";
    t += "</tr>\n";
  }
  blocks_.push_back({Block::Kind::raw, t + "</table>\n", 0, ""});
}

void HtmlReport::add_figure(const FigureFiles& figure, const std::string& caption) {
  figures_.push_back(figure);
  blocks_.push_back({Block::Kind::figure, "", figures_.size() - 1, caption});
}

std::string HtmlReport::html(const fs::path& dir) const {
  std::string h =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
      html_escape(title_) +
      "</title>\n<style>\nbody{font-family:sans-serif;max-width:1100px;margin:2em auto;}\n"
      "table{border-collapse:collapse;margin:1em 0;}\n"
      "th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:right;}\n"
      "th:first-child,td:first-child{text-align:left;}\ncaption{font-weight:bold;text-align:left;}\n"
      "figure{margin:1em 0;}\nimg{max-width:100%;}\n</style>\n</head>\n<body>\n<h1>" +
      html_escape(title_) + "</h1>\n";
  for (const auto& b : blocks_) {
    switch (b.kind) {
      case Block::Kind::section: h += "<h2>" + html_escape(b.text) + "</h2>\n"; break;
      case Block::Kind::paragraph: h += "<p>" + html_escape(b.text) + "</p>\n"; break;
      case Block::Kind::raw: h += b.text; break;
      case Block::Kind::figure: {
        const auto& f = figures_[b.figure];
        const std::string svg = html_escape(relative_inside(f.svg, dir));
        const std::string png = html_escape(relative_inside(f.png, dir));
        h += "<figure>\n<img src=\"" + svg + "\" alt=\"" + html_escape(b.caption) +
             "\">\n<figcaption>" + html_escape(b.caption) + " (<a href=\"" + png +
             "\">PNG</a>, <a href=\"" + svg + "\">SVG</a>)</figcaption>\n</figure>\n";
        break;
      }
    }
  }
  return h + "</body>\n</html>\n";
}

fs::path HtmlReport::write(const fs::path& dir, bool overwrite) const {
  for (const auto& f : figures_) {
    for (const auto& p : {f.svg, f.png}) {
      if (!fs::exists(p)) throw InputError(p.string(), "", "figure file of the report is missing");
    }
  }
  const std::string page = html(dir);  // checks that the figures are inside dir
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir.string(), "", "cannot create the report folder: " + ec.message());
  const fs::path index = dir / "index.html";
  axisid::write_file_atomic(index, page, overwrite);
  return index;
}

}  // namespace axisid::report
