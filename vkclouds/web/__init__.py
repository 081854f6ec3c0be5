"""The page `vkclouds preview` serves (preview.html, preview.js): the exports in three.js."""
