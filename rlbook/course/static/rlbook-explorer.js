// rlbook book sites: a slider over an explorer's frames, rendered at build time.
document.addEventListener("DOMContentLoaded", function () {
  document.querySelectorAll(".rlbook-explorer input[type=range]").forEach(function (input) {
    var box = input.closest(".rlbook-explorer");
    var frames = box.querySelectorAll(".rlbook-frame");
    var summaries = box.querySelectorAll(".rlbook-summary");
    var readout = box.querySelector(".rlbook-slider output");
    var values = input.dataset.values.split(" ");
    function show() {
      var k = Number(input.value);
      frames.forEach(function (f, i) { f.hidden = i !== k; });
      summaries.forEach(function (s, i) { s.hidden = i !== k; });
      readout.textContent = values[k];
    }
    input.addEventListener("input", show);
    show();
  });
});

// Printing (or saving as PDF) unfolds every folded block, the instructor's
// solutions included, and folds back afterwards what was folded.
(function () {
  var opened = [];
  window.addEventListener("beforeprint", function () {
    opened = Array.prototype.filter.call(document.querySelectorAll("details"), function (d) {
      return !d.open;
    });
    opened.forEach(function (d) { d.open = true; });
  });
  window.addEventListener("afterprint", function () {
    opened.forEach(function (d) { d.open = false; });
    opened = [];
  });
})();

// Search results: the summary under each hit is the page's text; leave out the
// theme's buttons and show math as plain words (\gamma -> gamma), not raw TeX.
document.addEventListener("DOMContentLoaded", function () {
  if (typeof Search === "undefined" || !Search.htmlToText) return;
  var original = Search.htmlToText;
  var chrome = ".theme-switch-button, .bd-header-article, .header-article-items, " +
    ".prev-next-area, .rlbook-explorer, nav, .toctree-wrapper, .copybtn";
  function plain(tex) {
    return tex.replace(/\\[()[\]]/g, " ").replace(/\\([A-Za-z]+)/g, "$1")
      .replace(/\\(.)/g, "$1").replace(/[{}]/g, "").replace(/\s+/g, " ").trim();
  }
  Search.htmlToText = function (html, anchor) {
    var doc = new DOMParser().parseFromString(html, "text/html");
    doc.querySelectorAll(chrome).forEach(function (el) { el.remove(); });
    doc.querySelectorAll(".math").forEach(function (el) {
      el.textContent = " " + plain(el.textContent) + " ";
    });
    return original(doc.documentElement.outerHTML, anchor);
  };
});
